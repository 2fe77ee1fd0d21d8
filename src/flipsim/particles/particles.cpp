#include "flipsim/particles/particles.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

void Particles::clear() {
    for (int c = 0; c < channel_count(); ++c) channel(c).clear();
}
void Particles::reserve(size_t n) {
    for (int c = 0; c < channel_count(); ++c) channel(c).reserve(n);
}
void Particles::push_back(const Vec3d& p, const Vec3d& v) {
    x.push_back(float(p.x)); y.push_back(float(p.y)); z.push_back(float(p.z));
    vx.push_back(float(v.x)); vy.push_back(float(v.y)); vz.push_back(float(v.z));
    if (affine_on_)
        for (std::vector<float>& c : affine) c.push_back(0.0f);
}

void Particles::set_affine(bool on) {
    affine_on_ = on;
    for (std::vector<float>& c : affine) {
        if (on) c.resize(size(), 0.0f);
        else std::vector<float>().swap(c);
    }
}

void Particles::permute(std::span<const uint32_t> order, std::vector<float>& scratch) {
    const size_t n = size();
    scratch.resize(n);
    for (int c = 0; c < channel_count(); ++c) {
        std::vector<float>& ch = channel(c);
        const float* src = ch.data();
        float* dst = scratch.data();
        parallel_for_each(n, [&](size_t i) { dst[i] = src[order[i]]; }, 16384);
        ch.swap(scratch);
    }
}

void Particles::compact(std::span<const uint8_t> keep) {
    for (int c = 0; c < channel_count(); ++c) {
        std::vector<float>& ch = channel(c);
        size_t o = 0;
        for (size_t i = 0; i < ch.size(); ++i)
            if (keep[i]) ch[o++] = ch[i];
        ch.resize(o);
    }
}

}  // namespace flipsim
