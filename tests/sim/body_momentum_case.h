// A body moving through a free ball of liquid shares its momentum with it (issue 33's momentum
// case), at any resolution: the fast suite runs it at 32³, the slow label at 40³ and 48³.
#pragma once
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"
#include "../test_util.h"

namespace flipsim::test {

/// Zero gravity, APIC: a neutrally buoyant 4 cm ball set moving at `velocity` (a JSON array)
/// inside a free 12 cm ball of liquid, `resolution`³ over 0.4 m, for 1 s. The total momentum of
/// liquid and body holds within 1 % after the first frame and over the second.
inline void expect_body_momentum_held(int resolution, const char* velocity) {
    SCOPED_TRACE(std::to_string(resolution) + "³, velocity " + velocity);
    Simulation sim(io::parse_scene(std::string(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": )") +
                                       std::to_string(resolution) + R"(},
        "gravity": [0,0,0], "solver": {"transfer": "apic"},
        "liquids": [{"shape": "sphere", "center": [0.2,0.2,0.2], "radius": 0.12}],
        "obstacles": [{"shape": "sphere", "center": [0.15,0.2,0.2], "radius": 0.04,
                       "motion": {"type": "rigid", "density": 1000, "velocity": )" + velocity + R"(}}],
        "output": {"fps": 30, "frames": 30}})",
                                   "momentum.json"));
    const double m = sim.particle_mass();
    const double mb = sim.scene().obstacles[0].motion.rigid.mass.mass;
    auto liquid = [&] { return momentum(std::as_const(sim).particles(), m); };
    auto total = [&] { return liquid() + sim.bodies()[0].state.v * mb; };
    const Vec3d p0 = total();
    sim.advance_frame();
    // The body sets the liquid around it moving: its added mass (half the liquid it displaces)
    // takes a third of its momentum. The body pays what the particles received
    // (stages/body_ledger.h), so even that sudden start holds the total (it lost 1.3 % without).
    const Vec3d p1 = total();
    EXPECT_GT(liquid().x, 0.25 * p0.x);
    EXPECT_LT(length(p1 - p0), 0.01 * length(p0));
    for (int f = 1; f < 30; ++f) sim.advance_frame();
    const Vec3d p30 = total();
    std::printf("momentum, %d³, body velocity %s: |ΔP| / P after the first frame %.4f, over 1 s %.4f\n", resolution, velocity,
                length(p1 - p0) / length(p0), length(p30 - p0) / length(p0));
    EXPECT_LT(length(p30 - p1), 0.01 * length(p1));
    EXPECT_LT(length(p30 - p0), 0.01 * length(p0));
}

}  // namespace flipsim::test
