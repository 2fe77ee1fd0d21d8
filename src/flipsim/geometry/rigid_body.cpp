#include "flipsim/geometry/rigid_body.h"

#include <algorithm>
#include <cmath>

namespace flipsim {

namespace {
constexpr double kPi = 3.14159265358979323846;

Mat3 diagonal(double a, double b, double c) {
    Mat3 m;
    m.m[0][0] = a; m.m[1][1] = b; m.m[2][2] = c;
    return m;
}
Mat3 zero3() { return diagonal(0, 0, 0); }
Mat3 rotate_tensor(const Mat3& R, const Mat3& I) { return R * I * R.transposed(); }

/// Inverse of a symmetric positive definite 3x3 matrix (the cofactor formula).
Mat3 inverse(const Mat3& a) {
    const auto& m = a.m;
    Mat3 r;
    r.m[0][0] = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    r.m[0][1] = m[0][2] * m[2][1] - m[0][1] * m[2][2];
    r.m[0][2] = m[0][1] * m[1][2] - m[0][2] * m[1][1];
    r.m[1][0] = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    r.m[1][1] = m[0][0] * m[2][2] - m[0][2] * m[2][0];
    r.m[1][2] = m[0][2] * m[1][0] - m[0][0] * m[1][2];
    r.m[2][0] = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    r.m[2][1] = m[0][1] * m[2][0] - m[0][0] * m[2][1];
    r.m[2][2] = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    const double det = m[0][0] * r.m[0][0] + m[0][1] * r.m[1][0] + m[0][2] * r.m[2][0];
    for (auto& row : r.m)
        for (double& v : row) v /= det;
    return r;
}

/// The shape's point farthest along d, in its t = 0 placement.
Vec3d support_reference(const Shape& s, const std::vector<Vec3d>& hull, const Vec3d& d) {
    const double len = length(d);
    if (len == 0) return s.center;
    const Vec3d local = s.rotated ? s.rotation.transposed() * d : d;
    const auto place = [&](const Vec3d& p) { return s.center + (s.rotated ? s.rotation * p : p); };
    switch (s.kind) {
    case ShapeKind::Sphere: return s.center + d * (s.radius / len);
    case ShapeKind::Box: {
        const Vec3d h = (s.max - s.min) * 0.5;
        return place({local.x >= 0 ? h.x : -h.x, local.y >= 0 ? h.y : -h.y, local.z >= 0 ? h.z : -h.z});
    }
    case ShapeKind::Ellipsoid: {
        const Vec3d r = s.radii;
        const Vec3d rd(r.x * local.x, r.y * local.y, r.z * local.z);
        const double l = length(rd);
        return place(Vec3d(r.x * rd.x, r.y * rd.y, r.z * rd.z) / l);
    }
    case ShapeKind::Cylinder: {
        Vec3d p, radial = local;
        radial[s.axis] = 0;
        const double rl = length(radial);
        if (rl > 0) p = radial * (s.radius / rl);
        p[s.axis] = local[s.axis] >= 0 ? 0.5 * s.height : -0.5 * s.height;
        return place(p);
    }
    case ShapeKind::Mesh: {
        Vec3d best = s.center;
        double bv = -1e300;
        for (const Vec3d& p : hull) {
            const double v = dot(p, d);
            if (v > bv) { bv = v; best = p; }
        }
        return best;
    }
    case ShapeKind::Plane: break;
    }
    return s.center;
}
}  // namespace

Quat quat_from_rotation_vector(const Vec3d& r) {
    const double angle = length(r);
    if (angle == 0) return {};
    const double s = std::sin(0.5 * angle) / angle;
    return {std::cos(0.5 * angle), r.x * s, r.y * s, r.z * s};
}

Quat normalized(const Quat& q) {
    const double l = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    return {q.w / l, q.x / l, q.y / l, q.z / l};
}

Mat3 rotation_of(const Quat& q) {
    Mat3 R;
    const double w = q.w, x = q.x, y = q.y, z = q.z;
    R.m[0][0] = 1 - 2 * (y * y + z * z); R.m[0][1] = 2 * (x * y - w * z);     R.m[0][2] = 2 * (x * z + w * y);
    R.m[1][0] = 2 * (x * y + w * z);     R.m[1][1] = 1 - 2 * (x * x + z * z); R.m[1][2] = 2 * (y * z - w * x);
    R.m[2][0] = 2 * (x * z - w * y);     R.m[2][1] = 2 * (y * z + w * x);     R.m[2][2] = 1 - 2 * (x * x + y * y);
    return R;
}

MassProperties mass_properties(const Shape& s, double density) {
    MassProperties mp;
    mp.center = s.center;
    Mat3 local;  // per unit mass, in the shape's own axes
    switch (s.kind) {
    case ShapeKind::Sphere:
        mp.volume = 4.0 / 3.0 * kPi * s.radius * s.radius * s.radius;
        local = diagonal(0.4 * s.radius * s.radius, 0.4 * s.radius * s.radius, 0.4 * s.radius * s.radius);
        break;
    case ShapeKind::Box: {
        const Vec3d e = s.max - s.min;
        mp.volume = e.x * e.y * e.z;
        local = diagonal((e.y * e.y + e.z * e.z) / 12, (e.x * e.x + e.z * e.z) / 12, (e.x * e.x + e.y * e.y) / 12);
        break;
    }
    case ShapeKind::Ellipsoid: {
        const Vec3d r = s.radii;
        mp.volume = 4.0 / 3.0 * kPi * r.x * r.y * r.z;
        local = diagonal((r.y * r.y + r.z * r.z) / 5, (r.x * r.x + r.z * r.z) / 5, (r.x * r.x + r.y * r.y) / 5);
        break;
    }
    case ShapeKind::Cylinder: {
        const double r2 = s.radius * s.radius, h2 = s.height * s.height;
        mp.volume = kPi * r2 * s.height;
        const double across = (3 * r2 + h2) / 12;
        local = diagonal(across, across, across);
        local.m[s.axis][s.axis] = 0.5 * r2;
        break;
    }
    case ShapeKind::Mesh: {
        // The smeared indicator clamp(1/2 − φ/h, 0, 1) at the SDF grid's nodes: the solid the
        // grid describes, with its surface resolved to the node spacing.
        const SdfGrid& g = *s.mesh;
        const double h = g.dx, dv = h * h * h;
        double m0 = 0;
        Vec3d m1;
        double sxx = 0, syy = 0, szz = 0, sxy = 0, sxz = 0, syz = 0;
        for (int k = 0; k < g.n.z; ++k)
            for (int j = 0; j < g.n.y; ++j)
                for (int i = 0; i < g.n.x; ++i) {
                    const double f = std::clamp(0.5 - g.at(i, j, k) / h, 0.0, 1.0) * dv;
                    if (f == 0) continue;
                    const Vec3d p = g.origin + Vec3d(i, j, k) * h;
                    m0 += f;
                    m1 += p * f;
                    sxx += f * p.x * p.x; syy += f * p.y * p.y; szz += f * p.z * p.z;
                    sxy += f * p.x * p.y; sxz += f * p.x * p.z; syz += f * p.y * p.z;
                }
        mp.volume = m0;
        if (m0 > 0) mp.center = m1 / m0;
        const Vec3d c = mp.center;
        // Second moments about the centre, per unit volume.
        const double cxx = sxx / m0 - c.x * c.x, cyy = syy / m0 - c.y * c.y, czz = szz / m0 - c.z * c.z;
        const double cxy = sxy / m0 - c.x * c.y, cxz = sxz / m0 - c.x * c.z, cyz = syz / m0 - c.y * c.z;
        local = diagonal(cyy + czz, cxx + czz, cxx + cyy);
        local.m[0][1] = local.m[1][0] = -cxy;
        local.m[0][2] = local.m[2][0] = -cxz;
        local.m[1][2] = local.m[2][1] = -cyz;
        break;
    }
    case ShapeKind::Plane: break;
    }
    mp.mass = density * mp.volume;
    const Mat3 I = s.rotated && s.kind != ShapeKind::Mesh ? rotate_tensor(s.rotation, local) : local;
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) mp.inertia.m[a][b] = I.m[a][b] * mp.mass;
    return mp;
}

void RigidBodySpec::set_shape(const Shape& shape) {
    mass = mass_properties(shape, density);
    hull.clear();
    if (shape.kind != ShapeKind::Mesh) {
        // Support points in 400 directions spread over the sphere (a Fibonacci lattice), and
        // for a box its corners: the surface as contacts see it.
        constexpr int kN = 400;
        for (int i = 0; i < kN; ++i) {
            const double y = 1.0 - 2.0 * (i + 0.5) / kN, r = std::sqrt(std::max(0.0, 1.0 - y * y));
            const double phi = i * 2.399963229728653;
            hull.push_back(support_reference(shape, {}, Vec3d(r * std::cos(phi), y, r * std::sin(phi))));
        }
        // Support points of a box are its corners and of a cylinder its rims: add points over
        // their faces and sides, or an obstacle pressing into a face's middle goes unseen.
        const auto place = [&](const Vec3d& p) { return shape.center + (shape.rotated ? shape.rotation * p : p); };
        if (shape.kind == ShapeKind::Box) {
            const Vec3d h = (shape.max - shape.min) * 0.5;
            constexpr int kFace = 7;
            for (int a = 0; a < 3; ++a)
                for (int side = 0; side < 2; ++side)
                    for (int u = 0; u < kFace; ++u)
                        for (int v = 0; v < kFace; ++v) {
                            Vec3d p;
                            p[a] = side ? h[a] : -h[a];
                            p[(a + 1) % 3] = h[(a + 1) % 3] * (2.0 * u / (kFace - 1) - 1.0);
                            p[(a + 2) % 3] = h[(a + 2) % 3] * (2.0 * v / (kFace - 1) - 1.0);
                            hull.push_back(place(p));
                        }
        } else if (shape.kind == ShapeKind::Cylinder) {
            constexpr int kRings = 9, kAround = 32;
            for (int r = 0; r < kRings; ++r)
                for (int k = 0; k < kAround; ++k) {
                    const double ph = 2 * kPi * k / kAround;
                    Vec3d p;
                    p[(shape.axis + 1) % 3] = shape.radius * std::cos(ph);
                    p[(shape.axis + 2) % 3] = shape.radius * std::sin(ph);
                    p[shape.axis] = shape.height * (double(r) / (kRings - 1) - 0.5);
                    hull.push_back(place(p));
                }
        }
        return;
    }
    const SdfGrid& g = *shape.mesh;
    for (int k = 1; k + 1 < g.n.z; ++k)
        for (int j = 1; j + 1 < g.n.y; ++j)
            for (int i = 1; i + 1 < g.n.x; ++i) {
                if (!(g.at(i, j, k) <= 0)) continue;
                const bool edge = g.at(i - 1, j, k) > 0 || g.at(i + 1, j, k) > 0 || g.at(i, j - 1, k) > 0 ||
                                  g.at(i, j + 1, k) > 0 || g.at(i, j, k - 1) > 0 || g.at(i, j, k + 1) > 0;
                if (edge) hull.push_back(g.origin + Vec3d(i, j, k) * g.dx);
            }
    if (hull.size() > 4000) {  // every k-th: contacts test them all each substep
        const size_t k = (hull.size() + 3999) / 4000;
        std::vector<Vec3d> kept;
        for (size_t i = 0; i < hull.size(); i += k) kept.push_back(hull[i]);
        hull.swap(kept);
    }
}

RigidBodyState initial_state(const RigidBodySpec& spec) {
    RigidBodyState s;
    s.x = spec.mass.center;
    s.v = spec.velocity;
    s.w = spec.angular_velocity_degrees * (kPi / 180.0);
    constrain(spec, s.v, s.w);
    return s;
}

InverseMass inverse_mass(const RigidBodySpec& spec, const Quat& q) {
    InverseMass k;
    k.linear = zero3();
    for (int a = 0; a < 3; ++a)
        if (!spec.fixed_axes[a]) k.linear.m[a][a] = 1.0 / spec.mass.mass;
    // E (Eᵀ I E)⁻¹ Eᵀ for the free axes E: invert I with the fixed rows and columns made the
    // identity's, then zero them.
    Mat3 I = rotate_tensor(rotation_of(q), spec.mass.inertia);
    bool any_free = false;
    for (int a = 0; a < 3; ++a) {
        any_free = any_free || !spec.fixed_rotation[a];
        if (!spec.fixed_rotation[a]) continue;
        for (int b = 0; b < 3; ++b) I.m[a][b] = I.m[b][a] = 0;
        I.m[a][a] = 1;
    }
    k.angular = any_free ? inverse(I) : zero3();
    for (int a = 0; a < 3; ++a)
        if (spec.fixed_rotation[a])
            for (int b = 0; b < 3; ++b) k.angular.m[a][b] = k.angular.m[b][a] = 0;
    return k;
}

void constrain(const RigidBodySpec& spec, Vec3d& v, Vec3d& w) {
    for (int a = 0; a < 3; ++a) {
        if (spec.fixed_axes[a]) v[a] = 0;
        if (spec.fixed_rotation[a]) w[a] = 0;
    }
}

Vec3d gyroscopic_step(const RigidBodySpec& spec, const RigidBodyState& s, double dt) {
    const Mat3 I = rotate_tensor(rotation_of(s.q), spec.mass.inertia);
    const InverseMass k = inverse_mass(spec, s.q);
    return k.angular * cross(I * s.w, s.w) * dt;
}

Vec3d support_point(const Shape& shape, const RigidBodySpec& spec, const RigidBodyState& s, const Vec3d& dir) {
    const Mat3 R = rotation_of(s.q);
    const Vec3d p = support_reference(shape, spec.hull, R.transposed() * dir);
    return s.x + R * (p - spec.mass.center);
}

double body_sdf(const Shape& shape, const RigidBodySpec& spec, const RigidBodyState& s, const Vec3d& p) {
    return shape.sdf(spec.mass.center + rotation_of(s.q).transposed() * (p - s.x));
}

namespace {
// The other solid's SDF and outward normal at p.
double other_phi(const ContactOther& o, const Vec3d& p) {
    return o.spec ? body_sdf(*o.shape, *o.spec, *o.state, p) : o.phi(o.ctx, p);
}
Vec3d other_normal(const ContactOther& o, const Vec3d& p, double h) {
    const Vec3d g = central_difference([&](const Vec3d& q) { return other_phi(o, q); }, p, h);
    const double l = length(g);
    return l > 0 ? g / l : Vec3d(0, 1, 0);
}
}  // namespace

bool collide_with(const Shape& shape, const RigidBodySpec& spec, RigidBodyState& s, const ContactOther& other) {
    // The deepest point: this body's surface points inside the other, or the other body's
    // inside this one (then the normal is this body's, turned around).
    const Mat3 R = rotation_of(s.q);
    double depth = 0;
    Vec3d at, n;
    for (const Vec3d& h : spec.hull) {
        const Vec3d p = s.x + R * (h - spec.mass.center);
        const double d = -other_phi(other, p);
        if (d > depth) { depth = d; at = p; n = {}; }
    }
    double size = 0;
    {
        Vec3d lo, hi;
        shape.bounds(lo, hi);
        size = length(hi - lo);
    }
    const double h = 1e-4 * size;
    if (depth > 0) n = other_normal(other, at, h);
    if (other.spec) {
        const Mat3 Ro = rotation_of(other.state->q);
        for (const Vec3d& hp : other.spec->hull) {
            const Vec3d p = other.state->x + Ro * (hp - other.spec->mass.center);
            const double d = -body_sdf(shape, spec, s, p);
            if (d > depth) {
                depth = d;
                at = p;
                // This body's outward normal there, turned to point from the other to it.
                ContactOther self{&shape, &spec, &s};
                n = -other_normal(self, p, h);
            }
        }
    }
    if (!(depth > 0)) return false;
    // Push apart along n, shared by the inverse masses along n (a fixed axis takes none; all to
    // this body against an obstacle).
    const InverseMass ka = inverse_mass(spec, s.q);
    const InverseMass kb = other.spec ? inverse_mass(*other.spec, other.state->q) : InverseMass{};
    const Vec3d pa = ka.linear * n, pb = other.spec ? kb.linear * n : Vec3d();
    const double sa = dot(pa, n), sb = dot(pb, n);
    if (sa + sb > 0) {
        s.x += pa * (depth / (sa + sb));
        if (other.spec) other.state->x -= pb * (depth / (sa + sb));
    }
    const Vec3d ra = at - s.x;
    const Vec3d rb = other.spec ? at - other.state->x : Vec3d();
    auto rel = [&] {
        Vec3d vb = other.spec ? other.state->v + cross(other.state->w, rb) : (other.velocity ? other.velocity(other.ctx, at) : Vec3d());
        return s.v + cross(s.w, ra) - vb;
    };
    auto effective = [&](const Vec3d& d) {
        double k = dot(d, ka.linear * d) + dot(d, cross(ka.angular * cross(ra, d), ra));
        if (other.spec) {
            const Mat3 z = kb.linear;
            k += dot(d, z * d) + dot(d, cross(kb.angular * cross(rb, d), rb));
        }
        return k;
    };
    auto push = [&](const Vec3d& P) {
        apply_impulse(spec, s, at, P);
        if (other.spec) apply_impulse(*other.spec, *other.state, at, -P);
    };
    const double e = other.spec ? std::max(spec.restitution, other.spec->restitution) : spec.restitution;
    const double mu = other.spec ? std::min(spec.friction, other.spec->friction) : spec.friction;
    for (int it = 0; it < 4; ++it) {
        const double vn = dot(rel(), n);
        if (!(vn < 0)) break;
        const double kn = effective(n);
        if (!(kn > 0)) break;
        const double jn = -(it == 0 ? 1.0 + e : 1.0) * vn / kn;
        push(n * jn);
        if (it == 3 || mu <= 0) continue;
        const Vec3d v2 = rel();
        const Vec3d vt = v2 - n * dot(v2, n);
        const double st = length(vt);
        const Vec3d t = st > 0 ? vt / st : Vec3d();
        const double kt = st > 0 ? effective(t) : 0.0;
        if (kt > 0) push(t * -std::min(mu * jn, st / kt));
    }
    return true;
}

void apply_impulse(const RigidBodySpec& spec, RigidBodyState& s, const Vec3d& p, const Vec3d& P) {
    const InverseMass k = inverse_mass(spec, s.q);
    s.v += k.linear * P;
    s.w += k.angular * cross(p - s.x, P);
}

bool collide_with_walls(const Shape& shape, const RigidBodySpec& spec, const Vec3d& lo, const Vec3d& hi,
                        RigidBodyState& s) {
    bool touched = false;
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
            Vec3d n;  // into the domain
            n[a] = side == 0 ? 1.0 : -1.0;
            const Vec3d p = support_point(shape, spec, s, -n);
            const double depth = side == 0 ? lo[a] - p[a] : p[a] - hi[a];
            if (!(depth > 0)) continue;
            touched = true;
            if (!spec.fixed_axes[a]) s.x += n * depth;
            const Vec3d c = p + n * depth;  // the contact point, on the wall
            const InverseMass k = inverse_mass(spec, s.q);
            const Vec3d r = c - s.x;
            auto effective = [&](const Vec3d& d) { return dot(d, k.linear * d) + dot(d, cross(k.angular * cross(r, d), r)); };
            // Sequential impulses at the one contact: the friction's change of spin can bring
            // the point back toward the wall, so normal and friction alternate, the normal
            // one last.
            for (int it = 0; it < 4; ++it) {
                const double vn = dot(s.v + cross(s.w, r), n);
                if (!(vn < 0)) break;
                const double kn = effective(n);
                if (!(kn > 0)) break;
                const double jn = -(it == 0 ? 1.0 + spec.restitution : 1.0) * vn / kn;
                apply_impulse(spec, s, c, n * jn);
                if (it == 3 || spec.friction <= 0) continue;
                // Coulomb friction: stop the sliding, up to friction × the normal impulse.
                const Vec3d v2 = s.v + cross(s.w, r);
                const Vec3d vt = v2 - n * dot(v2, n);
                const double st = length(vt);
                const Vec3d t = st > 0 ? vt / st : Vec3d();
                const double kt = st > 0 ? effective(t) : 0.0;
                if (kt > 0) apply_impulse(spec, s, c, t * -std::min(spec.friction * jn, st / kt));
            }
        }
    return touched;
}

}  // namespace flipsim
