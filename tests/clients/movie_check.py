"""Reads a run's preview.mp4 with ffprobe (Debian's ffmpeg) and checks it against the scene:
H.264, yuv420p, the scene's fps and preview size, one video frame per saved frame. Also opens
the last preview PNG with matplotlib's reader and checks its size."""
import json
import os
import subprocess
import sys

import matplotlib.image as mpimg

out = sys.argv[1]
scene = json.load(open(os.path.join(out, "scene.json")))
pv = scene["output"]["preview"]
frames = scene["output"]["frames"] + 1
fail = []
def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        fail.append(what)

probe = subprocess.run(["ffprobe", "-v", "error", "-select_streams", "v:0", "-count_frames",
                        "-show_entries", "stream=codec_name,pix_fmt,r_frame_rate,nb_read_frames,width,height",
                        "-of", "json", os.path.join(out, "preview.mp4")], capture_output=True, text=True)
check(probe.returncode == 0, "ffprobe reads preview.mp4 " + probe.stderr.strip())
st = json.loads(probe.stdout)["streams"][0] if probe.returncode == 0 else {}
check(st.get("codec_name") == "h264", "codec h264: %s" % st.get("codec_name"))
check(st.get("pix_fmt") == "yuv420p", "pix_fmt yuv420p: %s" % st.get("pix_fmt"))
num, den = (int(x) for x in st.get("r_frame_rate", "0/1").split("/"))
check(abs(num / den - scene["output"]["fps"]) < 1e-6, "frame rate %s = fps %g" % (st.get("r_frame_rate"), scene["output"]["fps"]))
check(int(st.get("nb_read_frames", -1)) == frames, "%s video frames = %d saved frames" % (st.get("nb_read_frames"), frames))
check((st.get("width"), st.get("height")) == (pv["width"], pv["height"]), "size %sx%s" % (st.get("width"), st.get("height")))
img = mpimg.imread(os.path.join(out, "preview", "frame_%04d.png" % (frames - 1)))
check(img.shape[:2] == (pv["height"], pv["width"]), "last preview PNG is %dx%d" % (img.shape[1], img.shape[0]))
sys.exit(1 if fail else 0)
