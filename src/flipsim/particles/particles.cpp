#include "flipsim/particles/particles.h"

#include <type_traits>

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"

namespace flipsim {

void Particles::clear() {
    for_each_array([](auto& a) { a.clear(); });
}
void Particles::reserve(size_t n) {
    for_each_array([n](auto& a) { a.reserve(n); });
}
void Particles::resize(size_t n) {
    for_each_array([n](auto& a) { resize_tight(a, n); });
}
void Particles::append(const Particles& o) {
    auto add = [](auto& to, const auto& from) {
        reserve_tight(to, to.size() + from.size());
        to.insert(to.end(), from.begin(), from.end());
    };
    for (int c = 0; c < channel_count(); ++c) add(channel(c), o.channel(c));
    if (has(kAttrAge)) add(age, o.age);
    if (has(kAttrId)) add(id, o.id);
    if (has(kAttrSource)) add(source, o.source);
    if (has(kAttrColor))
        for (int c = 0; c < 3; ++c) add(color[c], o.color[c]);
}

void Particles::push_back(const Vec3d& p, const Vec3d& v) {
    x.push_back(float(p.x)); y.push_back(float(p.y)); z.push_back(float(p.z));
    vx.push_back(float(v.x)); vy.push_back(float(v.y)); vz.push_back(float(v.z));
    if (affine_on_)
        for (std::vector<float>& c : affine) c.push_back(0.0f);
    if (attributes_) {
        const size_t n = x.size();
        if (has(kAttrAge)) age.resize(n, 0.0f);
        if (has(kAttrId)) id.resize(n, 0u);
        if (has(kAttrSource)) source.resize(n, 0u);
        if (has(kAttrColor))
            for (std::vector<float>& c : color) c.resize(n, 0.0f);
    }
}

void Particles::set_affine(bool on) {
    affine_on_ = on;
    for (std::vector<float>& c : affine) {
        if (on) c.resize(size(), 0.0f);
        else std::vector<float>().swap(c);
    }
}

void Particles::set_attributes(uint32_t mask) {
    attributes_ = mask;
    const size_t n = size();
    auto keep = [&](auto& a, bool on) {
        using T = typename std::decay_t<decltype(a)>::value_type;
        if (on) a.resize(n, T{});
        else std::decay_t<decltype(a)>().swap(a);
    };
    keep(age, has(kAttrAge));
    keep(id, has(kAttrId));
    keep(source, has(kAttrSource));
    for (std::vector<float>& c : color) keep(c, has(kAttrColor));
}

void Particles::inherit(size_t to, size_t from) {
    if (has(kAttrAge)) age[to] = age[from];
    if (has(kAttrSource)) source[to] = source[from];
    if (has(kAttrColor))
        for (std::vector<float>& c : color) c[to] = c[from];
}

void Particles::permute(std::span<const uint32_t> order, std::vector<float>& scratch) {
    const size_t n = size();
    // Typed gathers (dst[i] = src[order[i]]) so the compiler vectorizes them (a memcpy per
    // element made binning 55 % slower at 64³); the float arrays swap with the scratch, the
    // uint32 attributes (id, source: only when asked for) go through a buffer of their own.
    auto gather = [&](const auto* src, auto* dst) {
        parallel_for_each(n, [&](size_t i) { dst[i] = src[order[i]]; }, 16384);
    };
    // Tight: the scratch swaps into a channel, so a doubled one would spread to all of them.
    resize_tight(scratch, n);
    std::vector<uint32_t> ints;
    for_each_array([&](auto& ch) {
        if constexpr (std::is_same_v<std::decay_t<decltype(ch)>, std::vector<float>>) {
            gather(ch.data(), scratch.data());
            ch.swap(scratch);
        } else {
            ints.resize(n);
            gather(ch.data(), ints.data());
            ch.swap(ints);
        }
    });
}

void Particles::compact(std::span<const uint8_t> keep) {
    for_each_array([&](auto& ch) {
        size_t o = 0;
        for (size_t i = 0; i < ch.size(); ++i)
            if (keep[i]) ch[o++] = ch[i];
        ch.resize(o);
    });
}

}  // namespace flipsim
