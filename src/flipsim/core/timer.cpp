#include "flipsim/core/timer.h"

namespace flipsim {

std::string_view stage_name(Stage s) {
    switch (s) {
        case Stage::Binning: return "binning";
        case Stage::P2G: return "p2g";
        case Stage::Labels: return "labels";
        case Stage::LevelSet: return "levelset";
        case Stage::Save: return "save";
        case Stage::Forces: return "forces";
        case Stage::Boundary: return "boundary";
        case Stage::Pressure: return "pressure";
        case Stage::Extrapolate: return "extrapolate";
        case Stage::G2P: return "g2p";
        case Stage::Advect: return "advect";
        case Stage::PushOut: return "pushout";
        case Stage::Density: return "density";
        case Stage::Output: return "output";
        case Stage::Sources: return "sources";
        case Stage::Viscosity: return "viscosity";
        case Stage::Count: break;
    }
    return "?";
}

}  // namespace flipsim
