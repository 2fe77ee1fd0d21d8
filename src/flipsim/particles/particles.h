/// @file particles/particles.h
/// Liquid particles as a struct of arrays (docs/architecture.md §3): float storage, one array per channel.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "flipsim/core/types.h"

namespace flipsim {

/// Optional per-particle attributes (output.particle_attributes), each kept only when a run
/// needs it: a bit mask of these.
enum ParticleAttribute : uint32_t {
    kAttrAge = 1u << 0,     ///< age: s since the particle was seeded
    kAttrId = 1u << 1,      ///< id: unique, kept for the particle's life
    kAttrSource = 1u << 2,  ///< source: its liquid's index, or the number of liquids + its source's
    kAttrColor = 1u << 3,   ///< color: r, g, b in [0, 1]
};

/// A colour channel as the particle cache stores it (uchar, round(255·c)), and back: what a
/// surface or preview made from the particles uses, so one made from the cache is the same.
inline uint8_t color_byte(float c) { return uint8_t(c <= 0.0f ? 0 : c >= 1.0f ? 255 : int(c * 255.0f + 0.5f)); }
inline float color_of_byte(uint8_t b) { return float(b) / 255.0f; }

struct Particles {
    std::vector<float> x, y, z, vx, vy, vz;
    /// APIC's affine velocity (Jiang et al. 2015), only in APIC runs (empty otherwise):
    /// affine[3a + d] = ∂u_a/∂x_d (1/s), the velocity gradient G2P measured at the particle.
    std::vector<float> affine[9];
    /// The attributes (empty unless on, set_attributes).
    std::vector<float> age;
    std::vector<uint32_t> id;
    std::vector<uint32_t> source;
    std::vector<float> color[3];

    size_t size() const { return x.size(); }
    bool empty() const { return x.empty(); }
    void clear();
    void reserve(size_t n);
    void push_back(const Vec3d& p, const Vec3d& v);
    Vec3d position(size_t i) const { return {x[i], y[i], z[i]}; }
    Vec3d velocity(size_t i) const { return {vx[i], vy[i], vz[i]}; }
    /// Reorders every channel and attribute: new[i] = old[order[i]]. `scratch` avoids a
    /// per-call allocation.
    void permute(std::span<const uint32_t> order, std::vector<float>& scratch);
    /// Keeps particles with keep[i] != 0, in order, on every channel and attribute.
    void compact(std::span<const uint8_t> keep);
    /// Channel c in order x, y, z, vx, vy, vz, then (with affine) affine[0..8], for loops that
    /// must treat them alike; channel_count() of them are in use.
    static constexpr int kChannels = 6;
    static constexpr int kAffineChannels = 9;
    int channel_count() const { return affine_on_ ? kChannels + kAffineChannels : kChannels; }
    /// Turns the affine channels on (zero for the particles already here) or off (dropped).
    void set_affine(bool on);
    bool affine_enabled() const { return affine_on_; }
    /// Keeps the attributes in `mask` (ParticleAttribute bits): new ones start at 0 for the
    /// particles already here, others are dropped.
    void set_attributes(uint32_t mask);
    uint32_t attributes() const { return attributes_; }
    bool has(ParticleAttribute a) const { return (attributes_ & a) != 0; }
    /// Particle `to` takes the attributes of particle `from` but its id (a reseeded particle
    /// carries on the liquid around it).
    void inherit(size_t to, size_t from);
    /// Resizes every channel and attribute (new particles all zero).
    void resize(size_t n);
    /// Appends `o`'s particles, which have the same channels and attributes.
    void append(const Particles& o);
    /// Calls f(vector) for every array in use, float or uint32: positions, velocities, affine,
    /// attributes. Loops that treat every particle array alike (permute, compact) use it.
    template <class F>
    void for_each_array(F&& f) {
        for (int c = 0; c < channel_count(); ++c) f(channel(c));
        if (has(kAttrAge)) f(age);
        if (has(kAttrId)) f(id);
        if (has(kAttrSource)) f(source);
        if (has(kAttrColor))
            for (std::vector<float>& c : color) f(c);
    }
    template <class F>
    void for_each_array(F&& f) const {
        const_cast<Particles*>(this)->for_each_array([&](const auto& a) { f(a); });
    }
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
    uint32_t attributes_ = 0;
};

}  // namespace flipsim
