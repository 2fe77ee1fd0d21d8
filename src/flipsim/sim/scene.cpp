#include "flipsim/sim/scene.h"

#include <cmath>

namespace flipsim {

int SolverSettings::resolved_extrapolation_layers() const {
    return extrapolation_layers > 0 ? extrapolation_layers : int(std::ceil(cfl)) + 2;
}

GridSpec Scene::grid() const {
    GridSpec g;
    g.n = resolution;
    g.origin = domain_min;
    g.dx = (domain_max.x - domain_min.x) / resolution.x;
    return g;
}

Scene default_dam_break(int res) {
    Scene s;
    s.name = "dam_break";
    s.resolution = {res, res, res};
    s.liquids.push_back({Shape::box({0, 0, 0}, {0.4, 0.8, 1.0}), {0, 0, 0}});
    return s;
}

std::string_view to_string(TransferKind k) {
    return k == TransferKind::Pic ? "pic" : (k == TransferKind::Apic ? "apic" : "flip");
}
std::string_view to_string(RunawayPolicy p) {
    return p == RunawayPolicy::Clamp ? "clamp" : p == RunawayPolicy::Remove ? "remove" : "stop";
}
std::string_view to_string(MeshFormat f) { return f == MeshFormat::Obj ? "obj" : "ply"; }
std::string_view to_string(ParticleFormat f) { return f == ParticleFormat::Vdb ? "vdb" : "ply"; }
std::string_view to_string(AdvectionScheme s) {
    switch (s) {
        case AdvectionScheme::Euler: return "euler";
        case AdvectionScheme::RK2: return "rk2";
        case AdvectionScheme::RK3: return "rk3";
        case AdvectionScheme::RK4: return "rk4";
    }
    return "?";
}
std::string_view to_string(PressureSolverKind s) {
    return s == PressureSolverKind::Mgpcg ? "mgpcg" : "mic0pcg";
}

}  // namespace flipsim
