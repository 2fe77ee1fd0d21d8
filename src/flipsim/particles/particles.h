/// @file particles/particles.h
/// Liquid particles as a struct of arrays (DESIGN.md §3): float storage, one array per channel.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "flipsim/core/types.h"

namespace flipsim {

struct Particles {
    std::vector<float> x, y, z, vx, vy, vz;
    /// APIC's affine velocity (Jiang et al. 2015), only in APIC runs (empty otherwise):
    /// affine[3a + d] = ∂u_a/∂x_d (1/s), the velocity gradient G2P measured at the particle.
    std::vector<float> affine[9];

    size_t size() const { return x.size(); }
    bool empty() const { return x.empty(); }
    void clear();
    void reserve(size_t n);
    void push_back(const Vec3d& p, const Vec3d& v);
    Vec3d position(size_t i) const { return {x[i], y[i], z[i]}; }
    Vec3d velocity(size_t i) const { return {vx[i], vy[i], vz[i]}; }
    /// Reorders every channel: new[i] = old[order[i]]. `scratch` avoids a per-call allocation.
    void permute(std::span<const uint32_t> order, std::vector<float>& scratch);
    /// Keeps particles with keep[i] != 0, in order, on every channel.
    void compact(std::span<const uint8_t> keep);
    /// Channel c in order x, y, z, vx, vy, vz, then (with affine) affine[0..8], for loops that
    /// must treat them alike; channel_count() of them are in use.
    static constexpr int kChannels = 6;
    static constexpr int kAffineChannels = 9;
    int channel_count() const { return affine_on_ ? kChannels + kAffineChannels : kChannels; }
    /// Turns the affine channels on (zero for the particles already here) or off (dropped).
    void set_affine(bool on);
    bool affine_enabled() const { return affine_on_; }
    std::vector<float>& channel(int c) {
        if (c >= kChannels) return affine[c - kChannels];
        std::vector<float>* all[kChannels] = {&x, &y, &z, &vx, &vy, &vz};
        return *all[c];
    }
    const std::vector<float>& channel(int c) const {
        return const_cast<Particles*>(this)->channel(c);
    }

  private:
    bool affine_on_ = false;
};

}  // namespace flipsim
