"""The bake and free operators: export, run flipsim as a child process, load the results.

flipsim runs as a separate program (nothing of it is linked into Blender), so a bake is a
subprocess: from a script `bpy.ops.flipsim.bake()` waits for it; from the UI the operator is
modal and polls the process on a timer, reading stats.csv (rewritten after every frame) for
the progress. Esc sends SIGTERM: flipsim stops within a substep, checkpoints the last whole frame and exits
with status 3, and the frames so far are loaded (Resume continues from the checkpoint).
"""
import json
import os
import shutil
import signal
import subprocess
import time

import bpy
from bpy.props import BoolProperty

from . import export, load

EXIT_INTERRUPTED = 3  # flipsim's status after SIGINT/SIGTERM (docs/outputs.md)
LOG_FILE = "flipsim.log"
# Everything a bake writes into the cache folder; free removes these and nothing else, so a
# cache directory pointed at a folder with other files in it loses only flipsim's.
CACHE_ENTRIES = ("particles", "surface", "vdb", "vtk", "preview", "checkpoint", "plots", "meshes",
                 "scene.json", "stats.csv", "bodies.csv", "preview.mp4", LOG_FILE,
                 export.SCENE_FILE, export.SIDECAR_FILE)


class BakeError(RuntimeError):
    pass


def find_flipsim(context):
    """The add-on preference, else $FLIPSIM, else `flipsim` on PATH."""
    addon = context.preferences.addons.get(__package__)
    path = addon.preferences.flipsim_path if addon is not None and addon.preferences else ""
    if path:
        path = bpy.path.abspath(path)
    else:
        path = os.environ.get("FLIPSIM") or shutil.which("flipsim") or ""
    if not path or not os.path.isfile(path):
        raise BakeError("flipsim not found%s: set it in the add-on preferences, or the FLIPSIM "
                        "environment variable, or put it on PATH" % (" at '%s'" % path if path else ""))
    return path


def find_domain(context):
    obj = getattr(context, "object", None)
    if obj is not None and obj.flipsim.role == "DOMAIN":
        return obj
    domains = [o for o in context.scene.objects if o.flipsim.role == "DOMAIN"]
    if not domains:
        raise BakeError("no object has the role DOMAIN")
    if len(domains) > 1:
        raise BakeError("several DOMAIN objects: make the one to bake active")
    return domains[0]


def cache_dir_of(domain):
    path = load.cache_path(domain)
    if path is None:
        raise BakeError("save the .blend file first, or give the domain an absolute cache directory")
    return path


def _stats_frames(cache_dir):
    """Frames finished after frame 0, from the rows of stats.csv."""
    try:
        with open(os.path.join(cache_dir, "stats.csv")) as f:
            return max(sum(1 for line in f if line.strip()) - 2, 0)
    except OSError:
        return 0


def _stats_stamp(cache_dir):
    try:
        st = os.stat(os.path.join(cache_dir, "stats.csv"))
        return st.st_mtime_ns, st.st_size, st.st_ino  # flipsim replaces it by a rename
    except OSError:
        return None


class Job:
    """One flipsim run for one domain."""

    def __init__(self, context, domain, resume, report):
        scene = context.scene
        self.domain_name = domain.name
        self.cache_dir = cache_dir_of(domain)
        exe = find_flipsim(context)
        if resume:
            try:
                with open(os.path.join(self.cache_dir, export.SIDECAR_FILE)) as f:
                    self.sidecar = json.load(f)
            except OSError:
                raise BakeError("nothing to resume in %s" % self.cache_dir)
            # The bake keeps its first frame; a later frame_end extends it.
            self.sidecar["frames"] = scene.frame_end - self.sidecar["frame_start"]
            with open(os.path.join(self.cache_dir, export.SIDECAR_FILE), "w") as f:
                json.dump(self.sidecar, f, indent=1)
            cmd = [exe, "run", "--resume", self.cache_dir, "--frames", str(self.sidecar["frames"])]
        else:
            if scene.frame_end < scene.frame_start:
                raise BakeError("the frame range is empty")
            for obj in scene.objects:  # rigid bodies must start from their own pose
                load.restore_rest(obj)
            keep = scene.frame_current, scene.frame_subframe
            load.suspended += 1
            try:
                scene_path, self.sidecar = export.build_scene(context, domain, self.cache_dir, report)
            except export.ExportError as e:
                raise BakeError(str(e))
            finally:
                scene.frame_set(keep[0], subframe=keep[1])
                load.suspended -= 1
            cmd = [exe, "run", scene_path, "--out", self.cache_dir]
        if domain.flipsim.threads > 0:
            cmd += ["--threads", str(domain.flipsim.threads)]
        self.frames = self.sidecar["frames"]
        self.log_path = os.path.join(self.cache_dir, LOG_FILE)
        self.log = open(self.log_path, "w")
        print("flipsim: " + " ".join(cmd))
        self.started = time.monotonic()
        self.stats_before = _stats_stamp(self.cache_dir)
        try:
            # Output to a file, not a pipe: nobody drains a pipe while the modal bake idles.
            self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, cwd=self.cache_dir)
        except OSError as e:
            self.log.close()
            raise BakeError("cannot start %s: %s" % (exe, e))
        self.cancelled = False

    def done_frames(self):
        return min(_stats_frames(self.cache_dir), self.frames)

    def poll(self):
        return self.proc.poll()

    def cancel(self):
        if self.proc.poll() is None and not self.cancelled:
            self.cancelled = True
            if hasattr(signal, "SIGTERM") and os.name == "posix":
                self.proc.send_signal(signal.SIGTERM)
            else:
                self.proc.terminate()

    def _wrote_frames(self):
        return _stats_stamp(self.cache_dir) not in (None, self.stats_before)

    def log_tail(self, lines=6):
        try:
            with open(self.log_path, errors="replace") as f:
                text = [l.rstrip() for l in f if l.strip()]
        except OSError:
            return ""
        return " | ".join(text[-lines:])

    def finish(self, context, report):
        """Loads what the run left; returns the operator's result set."""
        rc = self.proc.wait()
        self.log.close()
        seconds = time.monotonic() - self.started
        domain = bpy.data.objects.get(self.domain_name)
        if domain is not None:
            domain.flipsim.is_baking = False
            if rc in (0, EXIT_INTERRUPTED) or self._wrote_frames():
                load.load_results(context.scene, domain, self.cache_dir, self.sidecar)
            else:  # refused before it started: what the cache holds is an older bake's
                load.clear_results(domain)
        got = domain.flipsim.cache_frames if domain is not None and domain.flipsim.is_baked else -1
        if rc == 0:
            report({"INFO"}, "flipsim: baked %d frames in %.1f s" % (self.frames, seconds))
            print("flipsim: bake finished: %d frames in %.2f s" % (self.frames, seconds))
            return {"FINISHED"}
        if rc == EXIT_INTERRUPTED and self.cancelled:
            report({"WARNING"}, "flipsim: cancelled after frame %d of %d (Resume continues)" % (max(got, 0), self.frames))
            return {"CANCELLED"}
        report({"ERROR"}, "flipsim exited with status %d: %s (log: %s)" % (rc, self.log_tail(), self.log_path))
        return {"CANCELLED"}


class FLIPSIM_OT_bake(bpy.types.Operator):
    """Export the scene, simulate it with flipsim and load the result (Esc cancels)"""
    bl_idname = "flipsim.bake"
    bl_label = "Bake"
    bl_options = {"REGISTER"}

    resume: BoolProperty(name="Resume", default=False, options={"SKIP_SAVE"},
                         description="Continue the cached run from its last checkpoint up to frame_end")

    _running = False  # one bake at a time (flipsim uses all cores anyway)

    @classmethod
    def poll(cls, context):
        return context.scene is not None and not cls._running

    def _start(self, context):
        try:
            domain = find_domain(context)
            return Job(context, domain, self.resume, self.report)
        except BakeError as e:
            self.report({"ERROR"}, str(e))
            return None

    def execute(self, context):
        # Scripts and `blender -b`: run to the end, printing the progress.
        job = self._start(context)
        if job is None:
            return {"CANCELLED"}
        shown = -1
        try:
            while job.poll() is None:
                done = job.done_frames()
                if done != shown:
                    print("flipsim: frame %d/%d" % (done, job.frames))
                    shown = done
                time.sleep(0.1)
        except KeyboardInterrupt:
            job.cancel()
        return job.finish(context, self.report)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        self.job = self._start(context)
        if self.job is None:
            return {"CANCELLED"}
        FLIPSIM_OT_bake._running = True
        bpy.data.objects[self.job.domain_name].flipsim.is_baking = True
        wm = context.window_manager
        self.timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, max(self.job.frames, 1))
        self._status(context, 0)
        return {"RUNNING_MODAL"}

    def _status(self, context, done):
        text = "flipsim: frame %d/%d" % (done, self.job.frames)
        text += " - cancelling, finishing the frame" if self.job.cancelled else " - Esc to cancel"
        if context.workspace is not None:
            context.workspace.status_text_set(text)
        domain = bpy.data.objects.get(self.job.domain_name)
        if domain is not None:
            domain.flipsim.bake_progress = 100.0 * done / max(self.job.frames, 1)
        for area in context.screen.areas if context.screen else ():
            if area.type == "PROPERTIES":
                area.tag_redraw()

    def modal(self, context, event):
        try:
            if event.type == "ESC" and event.value == "PRESS":
                self.job.cancel()
                self._status(context, self.job.done_frames())
                return {"RUNNING_MODAL"}
            if event.type != "TIMER":
                return {"PASS_THROUGH"}  # the interface stays usable during the bake
            done = self.job.done_frames()
            context.window_manager.progress_update(done)
            self._status(context, done)
            if self.job.poll() is None:
                return {"PASS_THROUGH"}
            self._end_modal(context)
            return self.job.finish(context, self.report)
        except Exception:
            # Never leave the timer, the status text or the "running" flag behind.
            self.cancel(context)
            raise

    def _end_modal(self, context):
        wm = context.window_manager
        if getattr(self, "timer", None) is not None:
            wm.event_timer_remove(self.timer)
            self.timer = None
            wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        domain = bpy.data.objects.get(self.job.domain_name)
        if domain is not None:
            domain.flipsim.is_baking = False
        FLIPSIM_OT_bake._running = False

    def cancel(self, context):
        # Blender ends the operator (window closed, file loaded): do not leave flipsim running.
        if getattr(self, "job", None) is not None:
            if self.job.poll() is None:
                self.job.cancel()
            self._end_modal(context)
        FLIPSIM_OT_bake._running = False


class FLIPSIM_OT_free(bpy.types.Operator):
    """Delete the domain's cache and empty the result meshes"""
    bl_idname = "flipsim.free"
    bl_label = "Free"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and not FLIPSIM_OT_bake._running

    def execute(self, context):
        try:
            domain = find_domain(context)
            cache_dir = cache_dir_of(domain)
        except BakeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        load.clear_results(domain)
        if os.path.isdir(cache_dir):
            for name in CACHE_ENTRIES:
                path = os.path.join(cache_dir, name)
                if os.path.isdir(path):
                    shutil.rmtree(path)
                elif os.path.exists(path):
                    os.remove(path)
            if not os.listdir(cache_dir):
                os.rmdir(cache_dir)
        self.report({"INFO"}, "flipsim: freed %s" % cache_dir)
        return {"FINISHED"}


classes = (FLIPSIM_OT_bake, FLIPSIM_OT_free)


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
