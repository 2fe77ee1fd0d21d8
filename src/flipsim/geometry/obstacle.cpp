#include "flipsim/geometry/obstacle.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace flipsim {

Keyframe Motion::key_at(double t) const {
    if (keys.empty()) return {t, {}, {}};
    if (t <= keys.front().time) return {t, keys.front().translate, keys.front().rotate_degrees};
    if (t >= keys.back().time) return {t, keys.back().translate, keys.back().rotate_degrees};
    size_t i = 1;
    while (keys[i].time < t) ++i;
    const Keyframe &a = keys[i - 1], &b = keys[i];
    const double f = (t - a.time) / (b.time - a.time);
    return {t, a.translate + (b.translate - a.translate) * f, a.rotate_degrees + (b.rotate_degrees - a.rotate_degrees) * f};
}

RigidTransform Motion::at(double t, const Vec3d& pivot) const {
    Vec3d d;
    Mat3 R;
    switch (kind) {
    case MotionKind::Static: return {};
    case MotionKind::Rigid: {
        const double h = t - body.t0;
        const Mat3 Rb = rotation_vector(body.w * h) * rotation_of(body.q);
        return {Rb, body.x + body.v * h - Rb * pivot};
    }
    case MotionKind::Constant:
        d = velocity * t;
        R = rotation_vector(angular_velocity_degrees * (t * 3.14159265358979323846 / 180.0));
        break;
    case MotionKind::Keyframes: {
        if (keys.empty()) return {};
        const Keyframe k = key_at(t);
        d = k.translate;
        R = rotation_xyz_degrees(k.rotate_degrees);
        break;
    }
    }
    // x_world = pivot + d + R (x - pivot)  =  R x + (pivot + d - R pivot)
    return {R, pivot + d - R * pivot};
}

namespace {
void corners_of(const Vec3d& lo, const Vec3d& hi, Vec3d out[8]) {
    for (int c = 0; c < 8; ++c) out[c] = {(c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z};
}
}  // namespace

SolidStep::SolidStep(const std::vector<Obstacle>& obstacles, double t0, double dt) : t0_(t0), dt_(dt) {
    placed_.reserve(obstacles.size());
    for (const Obstacle& o : obstacles) {
        Placed p;
        p.obstacle = &o;
        p.moving = o.motion.kind != MotionKind::Static;
        Vec3d lo, hi;
        o.shape.bounds(lo, hi);
        p.lo = lo;
        p.hi = hi;
        if (o.deforming()) {  // no rigid motion (the scene refuses one): its bounds over all frames
            p.lo = o.shape.sequence->lo;
            p.hi = o.shape.sequence->hi;
            max_speed_ = std::max(max_speed_, o.shape.sequence->max_speed);
            p.moving = true;
            placed_.push_back(p);
            continue;
        }
        const bool finite = std::isfinite(lo.x) && std::isfinite(hi.x);
        if (p.moving) {
            Vec3d c[8];
            corners_of(lo, hi, c);
            const double inf = std::numeric_limits<double>::infinity();
            p.lo = {inf, inf, inf};
            p.hi = {-inf, -inf, -inf};
            for (int s = 0; s <= kSamples; ++s) {
                p.at[s] = o.motion.at(t0 + dt * s / kSamples, o.pivot);
                for (int q = 0; q < 8 && finite; ++q) {
                    const Vec3d w = p.at[s].apply(c[q]);
                    for (int a = 0; a < 3; ++a) { p.lo[a] = std::min(p.lo[a], w[a]); p.hi[a] = std::max(p.hi[a], w[a]); }
                    if (s > 0 && dt > 0)
                        max_speed_ = std::max(max_speed_, length(w - p.at[s - 1].apply(c[q])) * kSamples / dt);
                }
            }
            if (!finite) { p.lo = lo; p.hi = hi; }
        }
        placed_.push_back(p);
    }
}

double SolidStep::phi_of(const Placed& o, const Vec3d& p, int s) const {
    if (o.obstacle->deforming()) return o.obstacle->shape.sequence->phi(p, t0_ + dt_ * s / kSamples);
    return o.obstacle->shape.sdf(o.moving ? o.at[s].inverse_apply(p) : p);
}

Vec3d SolidStep::deforming_velocity(const Placed& o, const Vec3d& p) const {
    return o.obstacle->shape.sequence->surface_velocity(p, t0_);
}

double SolidStep::phi(const Vec3d& p, int s) const {
    double best = std::numeric_limits<double>::infinity();
    for (const Placed& o : placed_) best = std::min(best, phi_of(o, p, s));
    return best;
}

int SolidStep::nearest(const Vec3d& p, int s) const {
    int best = -1;
    double bv = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < placed_.size(); ++i) {
        const double v = phi_of(placed_[i], p, s);
        if (v < bv) { bv = v; best = int(i); }
    }
    return best;
}

Vec3d SolidStep::normal(const Vec3d& p, double h, int s) const {
    const int i = nearest(p, s);
    if (i < 0) return {0, 1, 0};
    const Placed& o = placed_[size_t(i)];
    const Vec3d g = central_difference([&](const Vec3d& q) { return phi_of(o, q, s); }, p, h);
    const double len = length(g);
    return len > 0 ? g / len : Vec3d(0, 1, 0);
}

Vec3d SolidStep::velocity(const Vec3d& p) const {
    const int i = nearest(p, 0);
    if (i >= 0 && placed_[size_t(i)].obstacle->deforming()) return deforming_velocity(placed_[size_t(i)], p);
    if (i < 0 || !placed_[size_t(i)].moving || dt_ <= 0) return {};
    const Placed& o = placed_[size_t(i)];
    return (o.at[kSamples].apply(o.at[0].inverse_apply(p)) - p) / dt_;
}

Vec3d SolidStep::carry_to_end(const Vec3d& p, int s) const {
    const int i = nearest(p, s);
    if (i >= 0 && placed_[size_t(i)].obstacle->deforming())
        return p + deforming_velocity(placed_[size_t(i)], p) * (dt_ * (kSamples - s) / kSamples);
    if (i < 0 || !placed_[size_t(i)].moving) return p;
    const Placed& o = placed_[size_t(i)];
    return o.at[kSamples].apply(o.at[s].inverse_apply(p));
}

bool SolidStep::may_touch(const Vec3d& lo, const Vec3d& hi, double margin) const {
    for (const Placed& o : placed_) {
        bool overlap = true;
        for (int a = 0; a < 3; ++a)
            overlap = overlap && lo[a] <= o.hi[a] + margin && hi[a] >= o.lo[a] - margin;
        if (overlap) return true;
    }
    return false;
}

bool SolidStep::any_deforming() const {
    return std::any_of(placed_.begin(), placed_.end(), [](const Placed& p) { return p.obstacle->deforming(); });
}

bool any_moving(const std::vector<Obstacle>& obstacles) {
    return std::any_of(obstacles.begin(), obstacles.end(),
                       [](const Obstacle& o) { return o.moves(); });
}

double max_obstacle_speed(const std::vector<Obstacle>& obstacles, double t, double h) {
    return SolidStep(obstacles, t, h).max_speed();
}

}  // namespace flipsim
