#include "whitewater/whitewater.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/geometry/obstacle.h"

namespace flipsim::whitewater {

void Diffuse::push(const std::array<float, 3>& p, const std::array<float, 3>& v, Type t, float l) {
    x.push_back(p[0]); y.push_back(p[1]); z.push_back(p[2]);
    vx.push_back(v[0]); vy.push_back(v[1]); vz.push_back(v[2]);
    type.push_back(uint8_t(t));
    life.push_back(l);
}

Counts count(const Diffuse& d) {
    Counts c;
    for (uint8_t t : d.type) {
        if (t == kSpray) ++c.spray;
        else if (t == kFoam) ++c.foam;
        else ++c.bubbles;
    }
    return c;
}

namespace {

uint64_t mix64(uint64_t x) {  // splitmix64's finaliser
    x += 0x9e3779b97f4a7c15ULL;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}
double uniform(uint64_t& state) { state = mix64(state); return double(state >> 11) * (1.0 / 9007199254740992.0); }

/// Φ(I) of Ihmsen et al. eq. 1: 0 below lo, 1 above hi, linear between.
double clamp_potential(double I, double lo, double hi) { return (std::min(I, hi) - std::min(I, lo)) / (hi - lo); }

/// The two frames' fields at one time: s = 0 is frame a, 1 frame b.
class Blend {
  public:
    Blend(const Fields& a, const Fields& b, double s) : a_(a), b_(b), s_(s), g_(a.grid) {}
    const GridSpec& grid() const { return g_; }

    double phi_cell(int i, int j, int k) const {
        const size_t c = g_.cell_index(std::clamp(i, 0, g_.n.x - 1), std::clamp(j, 0, g_.n.y - 1), std::clamp(k, 0, g_.n.z - 1));
        return (1 - s_) * a_.phi[c] + s_ * b_.phi[c];
    }
    /// The velocity at a cell: the frames that hold it there, blended; false where neither does.
    bool vel_cell(int i, int j, int k, Vec3d& v) const {
        if (i < 0 || j < 0 || k < 0 || i >= g_.n.x || j >= g_.n.y || k >= g_.n.z) return false;
        const size_t c = g_.cell_index(i, j, k);
        const bool ia = a_.active[c], ib = b_.active[c];
        if (!ia && !ib) return false;
        const Vec3d va(a_.v[c][0], a_.v[c][1], a_.v[c][2]), vb(b_.v[c][0], b_.v[c][1], b_.v[c][2]);
        v = ia && ib ? va * (1 - s_) + vb * s_ : (ia ? va : vb);
        return true;
    }
    double phi(const Vec3d& x) const {
        int b[3];
        double t[3];
        corner(x, b, t);
        double sum = 0;
        for (int c = 0; c < 8; ++c)
            sum += weight(c, t) * phi_cell(b[0] + (c & 1), b[1] + ((c >> 1) & 1), b[2] + ((c >> 2) & 1));
        return sum;
    }
    /// Trilinear over the cells that hold a velocity (the others' weights dropped).
    bool velocity(const Vec3d& x, Vec3d& v) const {
        int b[3];
        double t[3];
        corner(x, b, t);
        Vec3d sum(0, 0, 0);
        double w = 0;
        for (int c = 0; c < 8; ++c) {
            Vec3d vc;
            if (!vel_cell(b[0] + (c & 1), b[1] + ((c >> 1) & 1), b[2] + ((c >> 2) & 1), vc)) continue;
            const double wc = weight(c, t);
            sum += vc * wc;
            w += wc;
        }
        if (!(w > 1e-6)) return false;
        v = sum / w;
        return true;
    }

  private:
    void corner(const Vec3d& x, int b[3], double t[3]) const {
        for (int a = 0; a < 3; ++a) {
            const double u = (x[a] - g_.origin[a]) / g_.dx - 0.5;
            b[a] = int(std::floor(u));
            t[a] = u - b[a];
        }
    }
    static double weight(int c, const double t[3]) {
        return ((c & 1) ? t[0] : 1 - t[0]) * (((c >> 1) & 1) ? t[1] : 1 - t[1]) * (((c >> 2) & 1) ? t[2] : 1 - t[2]);
    }
    const Fields &a_, &b_;
    double s_;
    GridSpec g_;
};

/// The kind the liquid around it makes a particle, with hysteresis between foam and spray: foam
/// (or a new particle) turns to spray half a cell above the surface, spray back to foam only
/// when it lands (φ ≤ 0). Without it foam that the interpolated fields lift a hair above the
/// surface would flicker to spray and back.
Type classify(double phi, double dx, Type was) {
    if (phi < -dx) return kBubble;
    if (was == kSpray) return phi > 0 ? kSpray : kFoam;
    return phi > 0.5 * dx ? kSpray : kFoam;
}

/// New particles of one step at time t, cell by cell (rows in order).
void emit(const Scene& scene, const Blend& f, int frame, int step, size_t room, const SolidStep& solids, Diffuse& out) {
    const WhitewaterSettings& w = scene.output.whitewater;
    const GridSpec& g = f.grid();
    const double dx = g.dx, dt = w.time_step;
    const Index3 n = g.n;
    std::vector<Diffuse> rows(size_t(n.y) * size_t(n.z));
    parallel_rows(n.y, n.z, [&](int j, int k) {
        Diffuse& mine = rows[size_t(k) * size_t(n.y) + size_t(j)];
        for (int i = 0; i < n.x; ++i) {
            const double phi = f.phi_cell(i, j, k);
            if (!(std::abs(phi) < 1.5 * dx)) continue;
            Vec3d u;
            if (!f.vel_cell(i, j, k, u)) continue;
            // Kinetic energy first: without it nothing is emitted (still water: none).
            const double pk = clamp_potential(0.5 * dot(u, u), w.energy_min, w.energy_max);
            if (pk <= 0) continue;
            // Vorticity by central differences (a neighbour without velocity counts as this cell).
            Vec3d d[3][2];
            for (int a = 0; a < 3; ++a)
                for (int side = 0; side < 2; ++side) {
                    Index3 q{i, j, k};
                    q[a] += side ? 1 : -1;
                    if (!f.vel_cell(q.x, q.y, q.z, d[a][side])) d[a][side] = u;
                }
            auto du = [&](int comp, int axis) { return (d[axis][1][comp] - d[axis][0][comp]) / (2 * dx); };
            const Vec3d curl(du(2, 1) - du(1, 2), du(0, 2) - du(2, 0), du(1, 0) - du(0, 1));
            const double pta = clamp_potential(length(curl), w.vorticity_min, w.vorticity_max);
            // Curvature κ = ∇·(∇φ/|∇φ|) from the 3³ stencil; a crest is convex (κ > 0) and moves out.
            auto p = [&](int a, int b, int c) { return f.phi_cell(i + a, j + b, k + c); };
            const double px = (p(1, 0, 0) - p(-1, 0, 0)) / (2 * dx), py = (p(0, 1, 0) - p(0, -1, 0)) / (2 * dx),
                         pz = (p(0, 0, 1) - p(0, 0, -1)) / (2 * dx);
            const double pxx = (p(1, 0, 0) - 2 * phi + p(-1, 0, 0)) / (dx * dx), pyy = (p(0, 1, 0) - 2 * phi + p(0, -1, 0)) / (dx * dx),
                         pzz = (p(0, 0, 1) - 2 * phi + p(0, 0, -1)) / (dx * dx);
            const double pxy = (p(1, 1, 0) - p(1, -1, 0) - p(-1, 1, 0) + p(-1, -1, 0)) / (4 * dx * dx);
            const double pxz = (p(1, 0, 1) - p(1, 0, -1) - p(-1, 0, 1) + p(-1, 0, -1)) / (4 * dx * dx);
            const double pyz = (p(0, 1, 1) - p(0, 1, -1) - p(0, -1, 1) + p(0, -1, -1)) / (4 * dx * dx);
            const double g2 = px * px + py * py + pz * pz;
            double pwc = 0;
            if (g2 > 1e-12) {
                const double kappa = (pxx * (py * py + pz * pz) + pyy * (px * px + pz * pz) + pzz * (px * px + py * py) -
                                      2 * (px * py * pxy + px * pz * pxz + py * pz * pyz)) /
                                     (g2 * std::sqrt(g2));
                const double speed = length(u);
                const double moving_out = speed > 0 ? (px * u.x + py * u.y + pz * u.z) / (std::sqrt(g2) * speed) : 0;
                if (kappa > 0 && moving_out >= 0.6) pwc = clamp_potential(kappa, w.curvature_min, w.curvature_max);
            }
            const double expected = pk * (w.trapped_air_rate * pta + w.wave_crest_rate * pwc) * dt;
            if (expected <= 0) continue;
            uint64_t h = mix64(mix64(mix64(uint64_t(frame) * 0x100000001b3ULL + uint64_t(step)) ^ g.cell_index(i, j, k)));
            // At most what is left of the cap (huge rates must not allocate before it applies).
            const double whole = std::min(std::floor(expected), double(room));
            const size_t count = size_t(whole) + (whole < double(room) && uniform(h) < expected - std::floor(expected) ? 1 : 0);
            for (size_t q = 0; q < count; ++q) {
                // A point of the cell in the liquid (Ihmsen emit around a liquid particle): up to
                // four tries, else none (a cell the surface only grazes).
                Vec3d x;
                bool found = false;
                for (int tries = 0; tries < 4 && !found; ++tries) {
                    x = g.origin + Vec3d(i + uniform(h), j + uniform(h), k + uniform(h)) * dx;
                    found = f.phi(x) <= 0;
                }
                if (!found) continue;
                Vec3d v = u;
                f.velocity(x, v);
                // Up to a step's travel ahead along the flow (Ihmsen's cylinder around the
                // emitting particle): at a crest moving out, into the air as spray.
                x += v * (uniform(h) * dt);
                if (!solids.empty() && solids.phi(x) < 0) continue;  // kept out of obstacles
                mine.push({float(x.x), float(x.y), float(x.z)}, {float(v.x), float(v.y), float(v.z)}, classify(f.phi(x), dx, kFoam),
                          float(w.lifetime));
            }
        }
    });
    for (const Diffuse& r : rows)
        for (size_t q = 0; q < r.size() && room > 0; ++q, --room)
            out.push({r.x[q], r.y[q], r.z[q]}, {r.vx[q], r.vy[q], r.vz[q]}, Type(r.type[q]), r.life[q]);
}

}  // namespace

void advance(const Scene& scene, const Fields& a, const Fields& b, double t0, double t1, int frame, Diffuse& d) {
    const WhitewaterSettings& w = scene.output.whitewater;
    const GridSpec& g = a.grid;
    const double dx = g.dx;
    const int steps = std::max(1, int(std::lround((t1 - t0) / w.time_step)));
    const double dt = (t1 - t0) / steps;
    const Vec3d grav = scene.gravity, lo = g.origin, hi = g.max_corner();
    for (int step = 0; step < steps; ++step) {
        const double ta = t0 + step * dt, tb = t0 + (step + 1) * dt;
        const Blend now(a, b, (ta - t0) / (t1 - t0)), next(a, b, (tb - t0) / (t1 - t0));
        const SolidStep solids(scene.obstacles, tb, 0.0);
        // Move: each particle by the kind the liquid around it makes it now.
        std::vector<uint8_t> keep(d.size(), 1);
        parallel_for_each(d.size(), [&](size_t q) {
            Vec3d x(d.x[q], d.y[q], d.z[q]), v(d.vx[q], d.vy[q], d.vz[q]);
            const Type t = Type(d.type[q]);
            Vec3d u;
            const bool liquid = now.velocity(x, u);
            if (t == kSpray || (t == kFoam && !liquid)) v += grav * dt;
            else if (t == kFoam) v = u;
            else v += grav * (-w.buoyancy * dt) + ((liquid ? u : v) - v) * w.drag;
            x += v * dt;
            float life = d.life[q];
            if (t == kFoam) life -= float(dt);
            bool in = life > 0;
            for (int ax = 0; ax < 3; ++ax) in = in && x[ax] >= lo[ax] && x[ax] <= hi[ax];
            if (in && !solids.empty()) in = !(solids.phi(x) < 0);
            keep[q] = in;
            d.x[q] = float(x.x); d.y[q] = float(x.y); d.z[q] = float(x.z);
            d.vx[q] = float(v.x); d.vy[q] = float(v.y); d.vz[q] = float(v.z);
            d.life[q] = life;
            d.type[q] = uint8_t(classify(next.phi(x), dx, t));
        }, 4096);
        size_t m = 0;
        for (size_t q = 0; q < d.size(); ++q) {
            if (!keep[q]) continue;
            d.x[m] = d.x[q]; d.y[m] = d.y[q]; d.z[m] = d.z[q];
            d.vx[m] = d.vx[q]; d.vy[m] = d.vy[q]; d.vz[m] = d.vz[q];
            d.life[m] = d.life[q]; d.type[m] = d.type[q];
            ++m;
        }
        for (auto* c : {&d.x, &d.y, &d.z, &d.vx, &d.vy, &d.vz, &d.life}) c->resize(m);
        d.type.resize(m);
        const size_t cap = size_t(std::max(0, w.max_particles));
        if (m < cap) emit(scene, next, frame, step, cap - m, solids, d);
    }
}

}  // namespace flipsim::whitewater
