// Three frames of a small dam break through the library, then the same scene as a whole run
// with its files (what `flipsim run` writes) into OUT, stopped after frame 2 by on_frame.
//   flipsim_minimal [OUT]
#include <cstdio>

#include <flipsim/flipsim.h>

int main(int argc, char** argv) {
    try {
        const flipsim::Scene scene = flipsim::scene_from_json(R"({
            "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 24},
            "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.6, 1]}],
            "output": {"fps": 30, "frames": 3}})", "minimal.json", {"solver.flip_ratio=0.9"});
        flipsim::Simulation sim(scene);
        std::printf("flipsim %s: %zu particles\n", flipsim::version(), sim.particles().size());
        for (int k = 0; k < 3; ++k) {
            const flipsim::FrameStats f = sim.advance_frame();
            std::printf("frame %d  t = %.4f s  %d substeps  max speed %.3f m/s\n", f.frame, sim.time(), f.substeps, f.max_speed);
        }
        if (argc > 1) {
            flipsim::RunOptions o;
            o.out = argv[1];
            o.on_frame = [](int frame, const flipsim::FrameStats&) { return frame < 2; };
            const int code = flipsim::run(scene, o);
            std::printf("run into %s: exit %d\n", argv[1], code);
            return code == flipsim::kRunStopped ? 0 : 1;
        }
        return 0;
    } catch (const flipsim::InputError& e) {
        std::fprintf(stderr, "flipsim_minimal: %s\n", e.what());
        return 2;
    }
}
