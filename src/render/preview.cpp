#include "render/preview.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "flipsim/geometry/mesh.h"
#include "flipsim/geometry/transform.h"
#include "io/mesh_io.h"
#include "io/output.h"

namespace flipsim::render {

std::string preview_frame_name(int frame) { return io::frame_file_name("preview", frame, "png"); }

namespace {

using V = Vec3<float>;
constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr double kPi = 3.14159265358979323846;

V unit(const V& v) { return v / std::sqrt(dot(v, v)); }
V mul(const V& a, const V& b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
V vexp(const V& a) { return {std::exp(a.x), std::exp(a.y), std::exp(a.z)}; }
V mix(const V& a, const V& b, float t) { return a + (b - a) * t; }
V to_v(const Vec3d& d) { return {float(d.x), float(d.y), float(d.z)}; }

/// A triangle mesh with a normal per vertex, as the renderer draws it.
struct RenderMesh {
    std::vector<V> pos, nrm;
    std::vector<std::array<uint32_t, 3>> tri;

    void quad(V a, V b, V c, V d, V n) {  // counter-clockwise seen from where n points
        const uint32_t o = uint32_t(pos.size());
        for (const V& p : {a, b, c, d}) { pos.push_back(p); nrm.push_back(n); }
        tri.push_back({o, o + 1, o + 2});
        tri.push_back({o, o + 2, o + 3});
    }
};

enum class Material : uint8_t { Liquid, Particles, Floor, Wall, Ground, Obstacle, Whitewater };

/// Obstacle meshes at their reference placement (t = 0 without motion).
RenderMesh box_mesh(const Shape& s) {
    RenderMesh m;
    auto corner = [&](int n) {
        Vec3d p{(n & 1) ? s.max.x : s.min.x, (n & 2) ? s.max.y : s.min.y, (n & 4) ? s.max.z : s.min.z};
        return to_v(s.rotated ? s.center + s.rotation * (p - s.center) : p);
    };
    auto normal = [&](Vec3d n) { return to_v(s.rotated ? s.rotation * n : n); };
    // Each face's corners counter-clockwise seen from outside.
    m.quad(corner(0), corner(4), corner(6), corner(2), normal({-1, 0, 0}));
    m.quad(corner(1), corner(3), corner(7), corner(5), normal({1, 0, 0}));
    m.quad(corner(0), corner(1), corner(5), corner(4), normal({0, -1, 0}));
    m.quad(corner(2), corner(6), corner(7), corner(3), normal({0, 1, 0}));
    m.quad(corner(0), corner(2), corner(3), corner(1), normal({0, 0, -1}));
    m.quad(corner(4), corner(5), corner(7), corner(6), normal({0, 0, 1}));
    return m;
}

RenderMesh sphere_mesh(const Shape& s) {
    RenderMesh m;
    const int rings = 32, segs = 64;
    for (int r = 0; r <= rings; ++r)
        for (int k = 0; k <= segs; ++k) {
            const double th = kPi * r / rings, ph = 2 * kPi * k / segs;
            const Vec3d n{std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)};
            m.pos.push_back(to_v(s.center + n * s.radius));
            m.nrm.push_back(to_v(n));
        }
    for (int r = 0; r < rings; ++r)
        for (int k = 0; k < segs; ++k) {
            const uint32_t a = uint32_t(r * (segs + 1) + k), b = a + 1, c = a + uint32_t(segs + 1), d = c + 1;
            m.tri.push_back({a, b, d});
            m.tri.push_back({a, d, c});
        }
    return m;
}

/// The unit sphere's mesh stretched by the radii and turned; normals by the inverse transpose.
RenderMesh ellipsoid_mesh(const Shape& s) {
    Shape unit = Shape::sphere(Vec3d(), 1.0);
    RenderMesh m = sphere_mesh(unit);
    for (size_t i = 0; i < m.pos.size(); ++i) {
        const Vec3d u(m.pos[i][0], m.pos[i][1], m.pos[i][2]);
        const Vec3d local(u.x * s.radii.x, u.y * s.radii.y, u.z * s.radii.z);
        const Vec3d nl(u.x / s.radii.x, u.y / s.radii.y, u.z / s.radii.z);
        const Vec3d w = s.center + (s.rotated ? s.rotation * local : local);
        const Vec3d nw = s.rotated ? s.rotation * nl : nl;
        m.pos[i] = to_v(w);
        m.nrm[i] = to_v(nw / length(nw));
    }
    return m;
}

RenderMesh cylinder_mesh(const Shape& s) {
    RenderMesh m;
    Vec3d ax{0, 0, 0}, e1{0, 0, 0}, e2;
    ax[s.axis] = 1;
    e1[(s.axis + 1) % 3] = 1;
    e2 = cross(ax, e1);
    auto place = [&](const Vec3d& local) { return to_v(s.center + (s.rotated ? s.rotation * local : local)); };
    auto dir = [&](const Vec3d& local) { return to_v(s.rotated ? s.rotation * local : local); };
    const int segs = 64;
    const double h = 0.5 * s.height;
    for (int k = 0; k < segs; ++k) {
        const double p0 = 2 * kPi * k / segs, p1 = 2 * kPi * (k + 1) / segs;
        const Vec3d r0 = e1 * std::cos(p0) + e2 * std::sin(p0), r1 = e1 * std::cos(p1) + e2 * std::sin(p1);
        const uint32_t o = uint32_t(m.pos.size());
        for (const Vec3d& p : {r0 * s.radius - ax * h, r1 * s.radius - ax * h, r1 * s.radius + ax * h, r0 * s.radius + ax * h})
            m.pos.push_back(place(p));
        for (const Vec3d& n : {r0, r1, r1, r0}) m.nrm.push_back(dir(n));
        m.tri.push_back({o, o + 3, o + 2});
        m.tri.push_back({o, o + 2, o + 1});
        // Caps: a fan of flat triangles each.
        for (int cap = 0; cap < 2; ++cap) {
            const double sg = cap ? 1.0 : -1.0;
            const uint32_t c = uint32_t(m.pos.size());
            for (const Vec3d& p : {ax * (sg * h), r0 * s.radius + ax * (sg * h), r1 * s.radius + ax * (sg * h)}) {
                m.pos.push_back(place(p));
                m.nrm.push_back(dir(ax * sg));
            }
            if (cap) m.tri.push_back({c, c + 2, c + 1}); else m.tri.push_back({c, c + 1, c + 2});
        }
    }
    return m;
}

/// The plane clipped to the domain box (a convex polygon, fanned).
RenderMesh plane_mesh(const Shape& s, const Vec3d& lo, const Vec3d& hi) {
    RenderMesh m;
    std::vector<Vec3d> pts;
    for (int axis = 0; axis < 3; ++axis)
        for (int n = 0; n < 4; ++n) {  // the 4 box edges along this axis
            const int b = (axis + 1) % 3, c = (axis + 2) % 3;
            Vec3d p0, p1;
            p0[b] = p1[b] = (n & 1) ? hi[b] : lo[b];
            p0[c] = p1[c] = (n & 2) ? hi[c] : lo[c];
            p0[axis] = lo[axis];
            p1[axis] = hi[axis];
            const double d0 = dot(p0 - s.point, s.normal), d1 = dot(p1 - s.point, s.normal);
            if ((d0 <= 0) != (d1 <= 0)) pts.push_back(p0 + (p1 - p0) * (d0 / (d0 - d1)));
        }
    if (pts.size() < 3) return m;
    Vec3d c{0, 0, 0};
    for (const Vec3d& p : pts) c += p;
    c = c / double(pts.size());
    Vec3d e1 = cross(s.normal, std::abs(s.normal.x) < 0.9 ? Vec3d{1, 0, 0} : Vec3d{0, 1, 0});
    e1 = e1 / length(e1);
    const Vec3d e2 = cross(s.normal, e1);
    std::sort(pts.begin(), pts.end(), [&](const Vec3d& p, const Vec3d& q) {
        return std::atan2(dot(p - c, e2), dot(p - c, e1)) < std::atan2(dot(q - c, e2), dot(q - c, e1));
    });
    m.pos.push_back(to_v(c));
    m.nrm.push_back(to_v(s.normal));
    for (const Vec3d& p : pts) { m.pos.push_back(to_v(p)); m.nrm.push_back(to_v(s.normal)); }
    for (uint32_t k = 0; k < pts.size(); ++k)
        m.tri.push_back({0, 1 + k, 1 + (k + 1) % uint32_t(pts.size())});
    return m;
}

/// A mesh file's triangles placed as the scene places them; smooth normals except across
/// edges sharper than 40°, where each triangle keeps its own.
RenderMesh render_mesh(const TriangleMesh& t);

RenderMesh file_mesh(const Shape& s) {
    if (s.sequence) {  // a deforming mesh: its first frame (each frame re-places the vertices)
        TriangleMesh t;
        t.vertices = s.sequence->vertices.front();
        t.triangles = s.sequence->triangles;
        return render_mesh(t);
    }
    TriangleMesh t = io::read_mesh(s.placement.path);
    transform_mesh(t, s.placement.scale, rotation_xyz_degrees(s.placement.rotate_degrees), s.placement.translate);
    return render_mesh(t);
}

RenderMesh render_mesh(const TriangleMesh& t) {
    std::vector<Vec3d> vn(t.vertices.size(), Vec3d{0, 0, 0}), fn(t.triangles.size());
    for (size_t f = 0; f < t.triangles.size(); ++f) {
        const auto& tr = t.triangles[f];
        const Vec3d n = cross(t.vertices[tr[1]] - t.vertices[tr[0]], t.vertices[tr[2]] - t.vertices[tr[0]]);
        for (uint32_t v : tr) vn[v] += n;  // area-weighted
        const double l = length(n);
        fn[f] = l > 0 ? n / l : Vec3d{0, 0, 0};
    }
    RenderMesh m;
    for (size_t f = 0; f < t.triangles.size(); ++f) {
        const uint32_t o = uint32_t(m.pos.size());
        for (uint32_t v : t.triangles[f]) {
            const double l = length(vn[v]);
            const Vec3d n = l > 0 && dot(vn[v] / l, fn[f]) > 0.766 ? vn[v] / l : fn[f];
            m.pos.push_back(to_v(t.vertices[v]));
            m.nrm.push_back(to_v(n));
        }
        m.tri.push_back({o, o + 1, o + 2});
    }
    return m;
}

uint32_t hash32(uint32_t x) {  // lowbias32 (Wellons)
    x ^= x >> 16; x *= 0x7feb352dU; x ^= x >> 15; x *= 0x846ca68bU; x ^= x >> 16;
    return x;
}

/// A camera sample's random numbers (a counter hashed, so every pixel's stream is its own),
/// and what its shading passes back and forth about the sunlight on the surface the camera
/// sees directly (PreviewRenderer::render).
struct Rng {
    uint32_t state;
    bool soft = false;      ///< in: sample the sun's disk there (sunlight()), not one ray
    bool reuse = false;     ///< in: `sun` is the pixel's first sample's: use it on the same surface
    float vis = -1.0f;      ///< out: the sunlight's share that reached that surface (−1: none seen)
    V sun{0, 0, 0}, sun_n{0, 0, 0};  ///< out (in with reuse): the sunlight there and the normal
    uint32_t sun_geom = ~0u;         ///< out (in with reuse): the geometry it lit
    float next() { state = hash32(state + 0x9e3779b9U); return float(state >> 8) * (1.0f / 16777216.0f); }
};

float aces(float x) { return std::clamp((x * (2.51f * x + 0.03f)) / (x * (2.43f * x + 0.59f) + 0.14f), 0.0f, 1.0f); }
uint8_t to_srgb8(float linear) {
    const float c = aces(linear);
    const float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
    return uint8_t(std::lround(std::clamp(s, 0.0f, 1.0f) * 255.0f));
}

/// Blue at rest through cyan, green and yellow to red at `ref`.
V speed_colour(float speed, float ref) {
    static const V ramp[5] = {{0.05f, 0.15f, 0.75f}, {0.05f, 0.6f, 0.85f}, {0.2f, 0.75f, 0.25f}, {0.95f, 0.8f, 0.1f}, {0.85f, 0.1f, 0.05f}};
    const float t = std::clamp(speed / ref, 0.0f, 1.0f) * 4.0f;
    const int i = std::min(3, int(t));
    return mix(ramp[i], ramp[i + 1], t - float(i));
}

/// Whether Embree traces packets of `width` rays (4, 8 or 16) natively on this processor
/// rather than ray by ray.
bool traces_natively(RTCDevice device, int width) {
    const RTCDeviceProperty p = width == 16  ? RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED
                                : width == 8 ? RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED
                                             : RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED;
    return (width == 16 || width == 8 || width == 4) && rtcGetDeviceProperty(device, p) != 0;
}

struct Hit {
    bool hit = false;
    float t = kInf, u = 0, v = 0;
    unsigned geom = RTC_INVALID_GEOMETRY_ID, prim = 0;
    V ng;  ///< Embree's geometric normal (used for particles)
};

}  // namespace

struct PreviewRenderer::Impl {
    ~Impl() {
        if (device) rtcReleaseDevice(device);  // also when the constructor throws
    }
    Scene scene;
    Camera camera;
    RTCDevice device = nullptr;
    V up, sun;           ///< unit directions
    V sun_e1, sun_e2;    ///< the sun disk's plane
    float size = 1;      ///< the domain's largest extent
    float eps = 1e-4f;   ///< ray offset
    float wall_tolerance = 1e-5f;  ///< how close to a tank face the liquid's closing face lies
    /// What light meets inside the liquid: absorption per metre and the light it scatters
    /// towards the eye.
    struct Medium {
        V sigma, glow;
    };
    Medium water{{0, 0, 0}, {0.05f, 0.20f, 0.26f}};  ///< the default colour's (sigma set from the domain's size)
    float speed_ref = 1;
    struct Static {
        RenderMesh mesh;
        Material mat;
        V albedo;
    };
    std::vector<Static> statics;     ///< tank faces and ground
    /// The drawn tank faces, unshifted: the liquid's mesh closes exactly on them.
    struct TankFace {
        int axis;
        float plane;
        V inward;
        Material mat;
        V albedo;
    };
    std::vector<TankFace> tank_faces;
    std::vector<RenderMesh> obstacles;  ///< reference placement
    int floor_axis = 1;
    float floor_tile = 0.125f;
    /// Camera rays per packet: the widest Embree traces natively on this processor (16 with
    /// AVX-512, 8 with AVX2; a wider packet would be traced ray by ray), or 1.
    int packet = 1;
    Vec3d lo, hi;

    /// One frame's Embree scene and its geometry IDs' materials and meshes.
    struct Frame {
        RTCScene rtc = nullptr;
        std::vector<Material> mat;
        std::vector<const RenderMesh*> mesh;  ///< null for the liquid and the particles
        std::vector<V> albedo;
        const surface::SurfaceMesh* liquid = nullptr;
        const Particles* particles = nullptr;
        std::vector<RenderMesh> moved;  ///< obstacles placed at the frame's time
        ~Frame() { if (rtc) rtcReleaseScene(rtc); }
    };

    Hit intersect(const Frame& f, const V& o, const V& d, float tnear) const {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        RTCRayHit rh;
        rh.ray.org_x = o.x; rh.ray.org_y = o.y; rh.ray.org_z = o.z;
        rh.ray.dir_x = d.x; rh.ray.dir_y = d.y; rh.ray.dir_z = d.z;
        rh.ray.tnear = tnear;
        rh.ray.tfar = kInf;
        rh.ray.time = 0;
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(f.rtc, &ctx, &rh);
        Hit h;
        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
        h.hit = true;
        h.t = rh.ray.tfar;
        h.u = rh.hit.u;
        h.v = rh.hit.v;
        h.geom = rh.hit.geomID;
        h.prim = rh.hit.primID;
        h.ng = {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z};
        return h;
    }

    /// A material's colour at p: the floor's checker of tiles.
    V surface_albedo(Material m, const V& albedo, const V& p) const {
        if (m != Material::Floor) return albedo;
        const int b = (floor_axis + 1) % 3, c = (floor_axis + 2) % 3;
        const int ti = int(std::floor((p[b] - float(lo[b])) / floor_tile)), tj = int(std::floor((p[c] - float(lo[c])) / floor_tile));
        return (ti + tj) & 1 ? albedo * 0.82f : albedo;
    }

    /// What a ray that travelled inside the liquid brings back: the light behind, dimmed by
    /// the absorption `att`, plus the light the water scatters towards the eye (its own
    /// blue-green), so deep water reads as water rather than as black.
    V through(const V& att, const V& behind, const Medium& m) const { return mul(att, behind) + mul(V{1, 1, 1} - att, m.glow); }

    /// The medium of liquid of colour c (the particles' colour attribute): a layer a quarter
    /// of the domain's size deep lets c of the light through (σ = -ln c / (size / 4)), and it
    /// glows 0.3 c. The default water blue then looks much as plain water (σ 9.2, 3.2, 0.9 per
    /// domain size against 5, 1.5, 0.9), and an orange one lets red through and glows orange
    /// (water's own absorption, scaled by colour, left shallow layers of any colour yellowish).
    Medium coloured(const V& c) const {
        Medium m;
        for (int k = 0; k < 3; ++k) {
            m.sigma[k] = -std::log(std::max(c[k], 0.02f)) * (4.0f / size);
            m.glow[k] = 0.3f * c[k];
        }
        return m;
    }
    /// The medium behind a hit on the liquid's surface: its colour there, interpolated from the
    /// mesh's vertex colours (plain water without them).
    Medium medium_at(const Frame& f, const Hit& h) const {
        if (!f.liquid || f.liquid->colors.empty()) return water;
        const auto& tr = f.liquid->triangles[h.prim];
        const auto& C = f.liquid->colors;
        auto col = [&](uint32_t v) { return V{color_of_byte(C[v][0]), color_of_byte(C[v][1]), color_of_byte(C[v][2])}; };
        return coloured(col(tr[0]) * (1 - h.u - h.v) + col(tr[1]) * h.u + col(tr[2]) * h.v);
    }

    V sky(const V& d) const {
        const float h = dot(d, up);
        V c = h >= 0 ? mix(V{0.72f, 0.80f, 0.90f}, V{0.16f, 0.34f, 0.72f}, std::pow(h, 0.6f)) : V{0.32f, 0.31f, 0.30f};
        if (dot(d, sun) > 0.99756f) c += V{18.0f, 17.0f, 15.0f};  // the sun's disk (4°): highlights on the water
        return c;
    }

    /// The direction to point (u1, u2) ∈ [0, 1)² of the sun's 4° disk (uniform in the disk's
    /// tangent plane: radius √u1, angle 2π u2).
    V sun_direction(float u1, float u2) const {
        const float r = 0.0699f * std::sqrt(u1), a = 6.2831853f * u2;
        return unit(sun + sun_e1 * (r * std::cos(a)) + sun_e2 * (r * std::sin(a)));
    }

    /// Sunlight reaching p (normal n) through whatever lies toward the sun, over the sun's disk:
    /// six rays spread over it by the R2 sequence from a random start (no early exit when two
    /// agree: at a penumbra's outer fringe, where a sliver of the disk is hidden, two rays
    /// mostly agree, and such pixels stood out as specks).
    /// `first`: the light of the first of them, known already (the pixel's first pass traced
    /// that very ray: its random numbers start the same).
    V sunlight(const Frame& f, const V& p, const V& n, Rng& rng, const V* first = nullptr) const {
        const float u1 = rng.next(), u2 = rng.next();
        auto ray = [&](float a, float b) {
            const V l = sun_direction(a - std::floor(a), b - std::floor(b));
            const float ndl = dot(n, l);
            return ndl > 0 ? transmission(f, p + n * eps, l) * ndl : V{0, 0, 0};
        };
        V sum = first ? *first : ray(u1, u2);
        for (int k = 1; k < 6; ++k) sum += ray(u1 + 0.7548777f * float(k), u2 + 0.5698403f * float(k));
        return sum * (1.0f / 6.0f);
    }

    /// Liquid surface normal at a hit: interpolated (outward) and geometric (outward).
    void liquid_normals(const Frame& f, const Hit& h, V& ns, V& ng) const {
        const auto& tr = f.liquid->triangles[h.prim];
        const auto& N = f.liquid->normals;
        auto v3 = [](const std::array<float, 3>& a) { return V{a[0], a[1], a[2]}; };
        // Embree's Ng points as (v1 - v0) × (v2 - v0): outward for these counter-clockwise
        // triangles (the sphere test fails with the other sign).
        ng = unit(h.ng);
        const V n = v3(N[tr[0]]) * (1 - h.u - h.v) + v3(N[tr[1]]) * h.u + v3(N[tr[2]]) * h.v;
        const float l2 = dot(n, n);
        ns = l2 > 0 ? n / std::sqrt(l2) : ng;
    }

    /// Sunlight reaching a point along `l`: 0 behind an opaque surface; through the liquid,
    /// dimmed by absorption over the length travelled inside it. Two crossings of the liquid's
    /// surface are followed (out of the liquid the point lies in, or through one body of it):
    /// the shadow of what lies beyond them is left out, for speed.
    V transmission(const Frame& f, V o, const V& l) const {
        V T{1, 1, 1};
        float inside_from = 0;  // distance along the ray where the current inside stretch began
        bool inside = false, first = true, entered = false;
        float travelled = 0;
        Medium medium = water;
        for (int k = 0; k < 2; ++k) {
            const Hit h = intersect(f, o, l, eps);
            if (!h.hit) return T;
            if (f.mat[h.geom] != Material::Liquid) return {0, 0, 0};
            V ns, ng;
            liquid_normals(f, h, ns, ng);
            const bool entering = dot(l, ng) < 0;
            if (first && !entering) inside = true;  // the point lies in the liquid
            first = false;
            if (entering) {
                inside = true;
                inside_from = travelled + h.t;
                medium = medium_at(f, h);
            } else if (inside) {
                if (!entered) medium = medium_at(f, h);  // the point lies in the liquid: its colour where the light leaves
                T = mul(T, vexp(medium.sigma * -(travelled + h.t - inside_from)));
                inside = false;
            }
            entered = entered || entering;
            travelled += h.t;
            o = o + l * h.t;
        }
        return T;
    }

    /// `seen`: the camera sees this point directly. There rng.soft asks for the sun's disk to
    /// be sampled (sunlight()), and rng.vis gets the share of sunlight that arrived; elsewhere
    /// (through the water, in a reflection) one ray, where refraction hides the grain.
    /// With rng.reuse, rng.sun is the pixel's first sample's sunlight on `geom` (the same
    /// normal): a further sample that lands there takes it (the shadow varies little within a
    /// pixel, and its penumbra was sampled already where it does), and a soft one counts it as
    /// the first of its rays.
    V diffuse(const Frame& f, const V& p, const V& n, const V& albedo, Rng& rng, bool shadows, bool seen, uint32_t geom) const {
        V direct{0, 0, 0};
        const bool same = rng.reuse && rng.sun_geom == geom && dot(n, rng.sun_n) > 0.999f;
        if (shadows && seen && rng.soft) {
            const V light = sunlight(f, p, n, rng, same ? &rng.sun : nullptr);
            direct = mul(V{1.55f, 1.5f, 1.4f}, light);
            rng.sun = light, rng.sun_n = n, rng.sun_geom = geom;
        } else if (shadows && seen && same) {
            direct = mul(V{1.55f, 1.5f, 1.4f}, rng.sun);
        } else if (shadows) {
            const V l = sun_direction(rng.next(), rng.next());
            const float ndl = dot(n, l);
            const V T = ndl > 0 ? transmission(f, p + n * eps, l) : V{0, 0, 0};
            if (ndl > 0) direct = mul(V{1.55f, 1.5f, 1.4f} * ndl, T);
            if (seen) {
                rng.vis = (T.x + T.y + T.z) * (1.0f / 3.0f);
                rng.sun = T * std::max(ndl, 0.0f), rng.sun_n = n, rng.sun_geom = geom;
            }
        } else {
            const float ndl = dot(n, sun_direction(rng.next(), rng.next()));
            if (ndl > 0) direct = V{1.55f, 1.5f, 1.4f} * ndl;
        }
        const V ambient = V{0.30f, 0.34f, 0.42f} * (0.6f + 0.4f * dot(n, up));
        return mul(albedo, direct + ambient);
    }

    /// The first hits of n <= 16 camera rays from `o`, traced as packets of `packet` rays:
    /// adjacent pixels' rays visit the same nodes, which a packet traverses once for all of
    /// them (the frame 4 % faster than one by one, with AVX-512). Embree's packet and
    /// single-ray triangle tests do the same arithmetic, so the hits are intersect()'s but for
    /// ties between triangles (2 pixels in 7 million differ; 16, 8 and 4 wide agree exactly).
    void intersect_packet(const Frame& f, const V& o, const V* d, int n, Hit* out) const {
        for (int b = 0; b < n; b += packet) {
            const int m = std::min(packet, n - b);
            switch (packet) {
            case 16: intersect_k<16, RTCRayHit16, rtcIntersect16>(f, o, d + b, m, out + b); break;
            case 8: intersect_k<8, RTCRayHit8, rtcIntersect8>(f, o, d + b, m, out + b); break;
            case 4: intersect_k<4, RTCRayHit4, rtcIntersect4>(f, o, d + b, m, out + b); break;
            default:
                for (int l = 0; l < m; ++l) out[b + l] = intersect(f, o, d[b + l], 0.0f);
            }
        }
    }
    template <int K, class RayHitK, void (*Intersect)(const int*, RTCScene, RTCIntersectContext*, RayHitK*)>
    void intersect_k(const Frame& f, const V& o, const V* d, int n, Hit* out) const {
        alignas(64) int valid[K];
        alignas(64) RayHitK rh;
        for (int l = 0; l < K; ++l) {
            const V& dl = d[l < n ? l : 0];  // unused lanes: a copy of lane 0, masked off
            valid[l] = l < n ? -1 : 0;
            rh.ray.org_x[l] = o.x; rh.ray.org_y[l] = o.y; rh.ray.org_z[l] = o.z;
            rh.ray.dir_x[l] = dl.x; rh.ray.dir_y[l] = dl.y; rh.ray.dir_z[l] = dl.z;
            rh.ray.tnear[l] = 0.0f;
            rh.ray.tfar[l] = kInf;
            rh.ray.time[l] = 0;
            rh.ray.mask[l] = 0xFFFFFFFFu;
            rh.ray.id[l] = unsigned(l);
            rh.ray.flags[l] = 0;
            rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0][l] = RTC_INVALID_GEOMETRY_ID;
        }
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        Intersect(valid, f.rtc, &ctx, &rh);
        for (int l = 0; l < n; ++l) {
            Hit& h = out[l];
            h = Hit{};
            if (rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID) continue;
            h.hit = true;
            h.t = rh.ray.tfar[l];
            h.u = rh.hit.u[l];
            h.v = rh.hit.v[l];
            h.geom = rh.hit.geomID[l];
            h.prim = rh.hit.primID[l];
            h.ng = {rh.hit.Ng_x[l], rh.hit.Ng_y[l], rh.hit.Ng_z[l]};
        }
    }

    /// `m`: the liquid the ray travels in when `inside`.
    V radiance(const Frame& f, const V& o, const V& d, int depth, bool inside, bool shadows, Rng& rng, const Medium& m) const {
        return shade(f, o, d, intersect(f, o, d, 0.0f), depth, inside, shadows, rng, m);
    }

    /// The light along the ray from o in direction d whose first hit is h.
    V shade(const Frame& f, const V& o, const V& d, const Hit& h, int depth, bool inside, bool shadows, Rng& rng,
            const Medium& med) const {
        if (!h.hit) return inside ? V{0, 0, 0} : sky(d);
        const V att = inside ? vexp(med.sigma * -h.t) : V{1, 1, 1};
        const V p = o + d * h.t;
        const Material m = f.mat[h.geom];
        if (m == Material::Liquid && inside) {
            // Where the liquid's mesh closes on a drawn wall or the floor, the liquid touches
            // it: a ray from inside sees the wall there (it sits a tenth of a cell behind),
            // not an interface to air that would refract or reflect it.
            for (const TankFace& w : tank_faces)
                if (std::abs(p[w.axis] - w.plane) < wall_tolerance)
                    return through(att, diffuse(f, p, w.inward, surface_albedo(w.mat, w.albedo, p), rng, shadows, depth == 0, h.geom), med);
        }
        if (m == Material::Liquid) {
            V ns, ng;
            liquid_normals(f, h, ns, ng);
            const bool entering = dot(d, ng) < 0;
            V n = entering ? ns : -ns;
            const V g = entering ? ng : -ng;  // geometric normal on the ray's side
            if (dot(n, d) >= 0) n = g;        // interpolation past the silhouette
            const float eta = entering ? 1.0f / 1.33f : 1.33f;
            const float ci = -dot(d, n);
            const float k = 1 - eta * eta * (1 - ci * ci);
            const V r = d + n * (2 * ci);
            float F = 1;
            V t{0, 0, 0};
            if (k > 0) {
                const float ct = std::sqrt(k);
                t = unit(d * eta + n * (eta * ci - ct));
                const float c = entering ? ci : ct;
                const float q = 1 - c, q2 = q * q;
                F = 0.02f + 0.98f * q2 * q2 * q;
            }
            const V above = p + g * eps, below = p - g * eps;
            // The liquid a ray entering here travels in: its colour at this point.
            const Medium next = entering ? medium_at(f, h) : med;
            // A ray cut short inside the liquid shows the water's own light.
            if (depth >= 5) return through(att, inside ? med.glow : sky(r) * F, med);
            if (F >= 1) return through(att, radiance(f, above, r, depth + 1, inside, shadows, rng, med), med);  // total internal reflection
            // The first hit traces both rays where the reflection weighs (F > 10 %, towards
            // grazing); elsewhere, and deeper, the refraction is traced and the reflection taken
            // from the sky (or the water's own light inside). That bounds the rays per pixel and adds
            // no noise, as a random choice would. A traced reflection is shaded without shadows.
            const V reflected =
                depth == 0 && F > 0.1f ? radiance(f, above, r, depth + 1, inside, false, rng, med) : (inside ? med.glow : sky(r));
            return through(att, reflected * F + radiance(f, below, t, depth + 1, !inside, shadows, rng, next) * (1 - F), med);
        }
        V n, albedo = f.albedo[h.geom];
        if (m == Material::Whitewater) {
            n = unit(h.ng);
        } else if (m == Material::Particles) {
            n = unit(h.ng);
            const size_t q = h.prim;
            const Particles& P = *f.particles;
            albedo = speed_colour(std::sqrt(P.vx[q] * P.vx[q] + P.vy[q] * P.vy[q] + P.vz[q] * P.vz[q]), speed_ref);
        } else {
            const RenderMesh& rm = *f.mesh[h.geom];
            const auto& tr = rm.tri[h.prim];
            n = unit(rm.nrm[tr[0]] * (1 - h.u - h.v) + rm.nrm[tr[1]] * h.u + rm.nrm[tr[2]] * h.v);
            albedo = surface_albedo(m, albedo, p);
        }
        if (dot(n, d) > 0) n = -n;  // planes and walls are seen from either side
        return through(att, diffuse(f, p, n, albedo, rng, shadows, depth == 0, h.geom), med);
    }
};

PreviewRenderer::PreviewRenderer(const Scene& scene) : impl_(std::make_unique<Impl>()) {
    Impl& I = *impl_;
    I.scene = scene;
    I.camera = Camera::for_scene(scene);
    I.device = rtcNewDevice(nullptr);
    if (!I.device) throw std::runtime_error("cannot start Embree (rtcNewDevice failed)");
    for (const int w : {16, 8, 4})
        if (traces_natively(I.device, w)) {
            I.packet = w;
            break;
        }
    I.lo = scene.domain_min;
    I.hi = scene.domain_max;
    const Vec3d ext = I.hi - I.lo;
    I.size = float(std::max({ext.x, ext.y, ext.z}));
    I.eps = 2e-5f * I.size;
    I.wall_tolerance = float(1e-3 * scene.grid().dx);
    // Stronger than real water (about 0.45, 0.07, 0.02 per metre), scaled to the domain, so
    // that a shallow pool in a 1 m tank is visibly blue-green.
    I.water.sigma = V{5.0f, 1.5f, 0.9f} / I.size;
    const Vec3d up = scene_up(scene);
    I.up = to_v(up);
    Vec3d a, b;
    horizontal_axes(up, a, b);
    // The sun: 55° high, from the camera's left-behind side of the automatic view.
    const double az = -20.0 * kPi / 180.0, el = 55.0 * kPi / 180.0;
    I.sun = unit(to_v((b * std::cos(az) + a * std::sin(az)) * std::cos(el) + up * std::sin(el)));
    I.sun_e1 = unit(std::abs(I.sun.x) < 0.9f ? cross(I.sun, V{1, 0, 0}) : cross(I.sun, V{0, 1, 0}));
    I.sun_e2 = cross(I.sun, I.sun_e1);
    I.speed_ref = float(std::sqrt(2.0 * std::max(length(scene.gravity), 1e-6) * std::abs(dot(ext, up))));
    if (!(I.speed_ref > 0)) I.speed_ref = 1;

    // The tank's faces whose inside the camera sees; the floor is the face against gravity.
    int floor_face = 0;
    double best = -2;
    for (int face = 0; face < 6; ++face) {
        Vec3d out{0, 0, 0};
        out[face / 2] = (face & 1) ? 1 : -1;
        if (dot(out, -up) > best) { best = dot(out, -up); floor_face = face; }
    }
    I.floor_axis = floor_face / 2;
    const int fb = (I.floor_axis + 1) % 3, fc = (I.floor_axis + 2) % 3;
    I.floor_tile = float(std::max(ext[fb], ext[fc]) / 8.0);
    const Vec3d cam = I.camera.position;
    const int top_face = floor_face ^ 1;
    for (int face = 0; face < 6; ++face) {
        const int k = face / 2;
        const bool high = face & 1;
        const double plane = high ? I.hi[k] : I.lo[k];
        // A tank: open at the top, and the walls the camera sees from outside left out.
        if (face == top_face || (high ? cam[k] >= plane : cam[k] <= plane)) continue;
        const int b1 = (k + 1) % 3, b2 = (k + 2) % 3;
        // The liquid's mesh closes exactly on the domain's faces: the tank's faces sit a tenth
        // of a cell outside, so a ray meets the liquid's face first instead of either at random.
        const double out_shift = (high ? 1 : -1) * 0.1 * I.scene.grid().dx;
        // Each face reaches as far out as its neighbours are shifted, so no light leaks between them.
        const double reach = std::abs(out_shift);
        auto corner = [&](int u, int v, double shift) {
            Vec3d p;
            p[k] = plane + out_shift + shift;
            p[b1] = u ? I.hi[b1] + reach : I.lo[b1] - reach;
            p[b2] = v ? I.hi[b2] + reach : I.lo[b2] - reach;
            return to_v(p);
        };
        Vec3d inward{0, 0, 0};
        inward[k] = high ? -1 : 1;
        Impl::Static st;
        const bool is_floor = face == floor_face;
        st.mat = is_floor ? Material::Floor : Material::Wall;
        st.albedo = is_floor ? V{0.78f, 0.78f, 0.76f} : V{0.62f, 0.64f, 0.66f};
        I.tank_faces.push_back({k, float(plane), to_v(inward), st.mat, st.albedo});
        st.mesh.quad(corner(0, 0, 0), corner(1, 0, 0), corner(1, 1, 0), corner(0, 1, 0), to_v(inward));
        I.statics.push_back(std::move(st));
        if (is_floor) {
            // The ground around the tank, a little below its floor.
            Impl::Static g;
            g.mat = Material::Ground;
            g.albedo = V{0.20f, 0.21f, 0.20f};
            const double R = 30.0 * I.size, drop = out_shift + (high ? 1 : -1) * 1e-3 * I.size;
            auto gc = [&](double u, double v) {
                Vec3d p;
                p[k] = plane + drop;
                p[b1] = 0.5 * (I.lo[b1] + I.hi[b1]) + u * R;
                p[b2] = 0.5 * (I.lo[b2] + I.hi[b2]) + v * R;
                return to_v(p);
            };
            g.mesh.quad(gc(-1, -1), gc(1, -1), gc(1, 1), gc(-1, 1), to_v(inward));
            I.statics.push_back(std::move(g));
        }
    }
    for (const Obstacle& o : scene.obstacles) {
        switch (o.shape.kind) {
        case ShapeKind::Box: I.obstacles.push_back(box_mesh(o.shape)); break;
        case ShapeKind::Sphere: I.obstacles.push_back(sphere_mesh(o.shape)); break;
        case ShapeKind::Ellipsoid: I.obstacles.push_back(ellipsoid_mesh(o.shape)); break;
        case ShapeKind::Cylinder: I.obstacles.push_back(cylinder_mesh(o.shape)); break;
        case ShapeKind::Plane: I.obstacles.push_back(plane_mesh(o.shape, I.lo, I.hi)); break;
        case ShapeKind::Mesh: I.obstacles.push_back(file_mesh(o.shape)); break;
        }
    }
}

PreviewRenderer::~PreviewRenderer() = default;

const Camera& PreviewRenderer::camera() const { return impl_->camera; }

int PreviewRenderer::packet_width() const { return impl_->packet; }

void PreviewRenderer::set_packet_width(int width) {
    if (width != 1 && !traces_natively(impl_->device, width))
        throw std::invalid_argument("packet width " + std::to_string(width) + " is not one Embree traces natively here");
    impl_->packet = width;
}

Image PreviewRenderer::render(const PreviewContent& content, double time) const {
    const Impl& I = *impl_;
    Impl::Frame f;
    // Embree returns null when it runs out of memory: say so rather than write through it.
    auto check = [&](const void* p) {
        if (!p) throw std::runtime_error("Embree could not allocate the preview scene (error " + std::to_string(int(rtcGetDeviceError(I.device))) + ")");
    };
    f.rtc = rtcNewScene(I.device);
    check(f.rtc);
    // Built fresh every frame: Embree's Morton builder (low quality, scene and geometries
    // alike; on the scene alone it keeps the SAH builder) builds the liquid's 10^5-10^6
    // triangles 3x faster than its SAH builder, and its tree costs the frame's rays only a few
    // per cent more (the splash's frames 13 % faster on one thread).
    rtcSetSceneBuildQuality(f.rtc, RTC_BUILD_QUALITY_LOW);
    f.liquid = content.liquid && !content.liquid->triangles.empty() ? content.liquid : nullptr;
    f.particles = f.liquid || !content.particles || content.particles->empty() ? nullptr : content.particles;
    auto add = [&](RTCGeometry g, Material m, const RenderMesh* mesh, V albedo) {
        rtcSetGeometryBuildQuality(g, RTC_BUILD_QUALITY_LOW);
        rtcCommitGeometry(g);
        const unsigned id = rtcAttachGeometry(f.rtc, g);
        rtcReleaseGeometry(g);
        if (f.mat.size() <= id) { f.mat.resize(id + 1); f.mesh.resize(id + 1); f.albedo.resize(id + 1); }
        f.mat[id] = m;
        f.mesh[id] = mesh;
        f.albedo[id] = albedo;
    };
    auto add_triangles = [&](const float* xyz, size_t nv, const uint32_t* idx, size_t nt, Material m, const RenderMesh* mesh, V albedo) {
        if (nt == 0 || nv == 0) return;
        RTCGeometry g = rtcNewGeometry(I.device, RTC_GEOMETRY_TYPE_TRIANGLE);
        check(g);
        auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
        auto* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nt));
        if (!vb || !ib) rtcReleaseGeometry(g);
        check(vb);
        check(ib);
        std::copy(xyz, xyz + 3 * nv, vb);
        std::copy(idx, idx + 3 * nt, ib);
        add(g, m, mesh, albedo);
    };
    auto add_mesh = [&](const RenderMesh& rm, Material m, V albedo) {
        if (rm.tri.empty()) return;  // a plane that misses the domain
        add_triangles(&rm.pos.front().x, rm.pos.size(), rm.tri.front().data(), rm.tri.size(), m, &rm, albedo);
    };
    static_assert(sizeof(V) == 3 * sizeof(float) && sizeof(std::array<float, 3>) == 3 * sizeof(float));
    if (f.liquid)
        add_triangles(f.liquid->positions.data()->data(), f.liquid->positions.size(), f.liquid->triangles.data()->data(),
                      f.liquid->triangles.size(), Material::Liquid, nullptr, {});
    if (f.particles) {
        const Particles& P = *f.particles;
        RTCGeometry g = rtcNewGeometry(I.device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
        check(g);
        auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), P.size()));
        if (!vb) rtcReleaseGeometry(g);
        check(vb);
        // Spheres of 0.35 dx: at 8 particles per cell (0.5 dx apart) they overlap, so a
        // seeded block reads as a solid body rather than a lattice.
        const float r = float(0.35 * I.scene.grid().dx);
        for (size_t q = 0; q < P.size(); ++q) {
            vb[4 * q] = P.x[q]; vb[4 * q + 1] = P.y[q]; vb[4 * q + 2] = P.z[q]; vb[4 * q + 3] = r;
        }
        add(g, Material::Particles, nullptr, {});
    }
    if (content.whitewater && content.whitewater_type && !content.whitewater->empty()) {
        // Spray and foam as white spheres of 0.12 dx, bubbles as fainter ones of 0.08 dx.
        const auto& W = *content.whitewater;
        const auto& T = *content.whitewater_type;
        for (const bool bubbles : {false, true}) {
            size_t n = 0;
            for (size_t q = 0; q < W.size() && q < T.size(); ++q) n += (T[q] == 2) == bubbles;
            if (n == 0) continue;
            RTCGeometry g = rtcNewGeometry(I.device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
            check(g);
            auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), n));
            if (!vb) rtcReleaseGeometry(g);
            check(vb);
            const float r = float((bubbles ? 0.08 : 0.12) * I.scene.grid().dx);
            size_t m = 0;
            for (size_t q = 0; q < W.size() && q < T.size(); ++q) {
                if ((T[q] == 2) != bubbles) continue;
                vb[4 * m] = W[q][0]; vb[4 * m + 1] = W[q][1]; vb[4 * m + 2] = W[q][2]; vb[4 * m + 3] = r;
                ++m;
            }
            add(g, Material::Whitewater, nullptr, bubbles ? V{0.55f, 0.62f, 0.66f} : V{0.95f, 0.95f, 0.95f});
        }
    }
    for (const Impl::Static& s : I.statics) add_mesh(s.mesh, s.mat, s.albedo);
    f.moved.reserve(I.obstacles.size());
    const V obstacle_albedo{0.72f, 0.36f, 0.22f};
    for (size_t n = 0; n < I.obstacles.size(); ++n) {
        const Obstacle& o = I.scene.obstacles[n];
        if (o.deforming()) {
            TriangleMesh t;
            t.vertices = o.shape.sequence->vertices_at(time);
            t.triangles = o.shape.sequence->triangles;
            f.moved.push_back(render_mesh(t));
            add_mesh(f.moved.back(), Material::Obstacle, obstacle_albedo);
            continue;
        }
        if (o.motion.kind == MotionKind::Static) {
            add_mesh(I.obstacles[n], Material::Obstacle, obstacle_albedo);
            continue;
        }
        RigidTransform T = o.motion.at(time, o.pivot);
        if (o.rigid() && content.bodies)
            for (const BodyRow& b : *content.bodies)
                if (b.obstacle == n) {
                    Motion placed = o.motion;
                    placed.body = b.state;
                    T = placed.at(b.state.t0, o.pivot);
                }
        RenderMesh m = I.obstacles[n];
        for (V& p : m.pos) p = to_v(T.apply(Vec3d(p)));
        for (V& q : m.nrm) q = to_v(T.R * Vec3d(q));
        f.moved.push_back(std::move(m));
        add_mesh(f.moved.back(), Material::Obstacle, obstacle_albedo);
    }
    rtcCommitScene(f.rtc);
    if (const RTCError e = rtcGetDeviceError(I.device); e != RTC_ERROR_NONE)
        throw std::runtime_error("Embree failed to build the preview scene (error " + std::to_string(int(e)) + ")");

    const Camera& cam = I.camera;
    const int W = cam.width, H = cam.height;
    const int spp = I.scene.output.preview.samples;
    const V origin = to_v(cam.position);
    Vec3d c0, cx, cy;
    cam.image_plane(c0, cx, cy);
    const V corner = to_v(c0), rx = to_v(cx), uy = to_v(cy);
    // Camera sample s of pixel (x, y): its ray's direction and its own random numbers.
    auto camera_ray = [&](int x, int y, int s, Rng& rng) {
        const uint32_t pixel = uint32_t(y) * uint32_t(W) + uint32_t(x);
        // Sub-pixel positions: the R2 sequence shifted per pixel (stratified, no grid pattern).
        const float sx = float(hash32(pixel * 2 + 1) >> 8) * (1.0f / 16777216.0f);
        const float sy = float(hash32(pixel * 2 + 2) >> 8) * (1.0f / 16777216.0f);
        const float jx = std::fmod(sx + 0.7548777f * float(s), 1.0f), jy = std::fmod(sy + 0.5698403f * float(s), 1.0f);
        rng = Rng{hash32(pixel * 1031u + uint32_t(s) * 0x632be5abU + 7u)};
        return unit(corner + rx * (float(x) + jx) + uy * (float(y) + jy));
    };
    // The samples (x, y, s) of one row, up to 16 at a time: their first hits as a packet, then
    // each shaded on its own. out[n] gets sample n's light.
    // What a pixel's first sample found of the sunlight on the surface it sees directly.
    struct SunSeen {
        V light{0, 0, 0}, n{0, 0, 0};
        uint32_t geom = ~0u;
    };
    std::vector<SunSeen> suns(size_t(W) * size_t(H));
    struct Sample { int x, s; bool soft = false; };
    // `vis`: record each sample's rng.vis; `keep`: record its sunlight in suns; `reuse`: hand
    // it the pixel's recorded sunlight.
    auto trace_row = [&](int y, const std::vector<Sample>& todo, std::vector<V>& out, std::vector<float>* vis = nullptr,
                         bool keep = false, bool reuse = false) {
        out.resize(todo.size());
        if (vis) vis->resize(todo.size());
        V d[16];
        Rng rng[16];
        Hit h[16];
        for (size_t b = 0; b < todo.size(); b += 16) {
            const int n = int(std::min<size_t>(16, todo.size() - b));
            for (int l = 0; l < n; ++l) {
                const Sample& q = todo[b + size_t(l)];
                d[l] = camera_ray(q.x, y, q.s, rng[l]);
                rng[l].soft = q.soft;
                if (reuse) {
                    const SunSeen& sn = suns[size_t(y) * size_t(W) + size_t(q.x)];
                    rng[l].reuse = true;
                    rng[l].sun = sn.light, rng[l].sun_n = sn.n, rng[l].sun_geom = sn.geom;
                }
            }
            I.intersect_packet(f, origin, d, n, h);
            for (int l = 0; l < n; ++l) {
                out[b + size_t(l)] = I.shade(f, origin, d[l], h[l], 0, false, true, rng[l], I.water);
                if (vis) (*vis)[b + size_t(l)] = rng[l].vis;
                if (keep) suns[size_t(y) * size_t(W) + size_t(todo[b + size_t(l)].x)] = {rng[l].sun, rng[l].sun_n, rng[l].sun_geom};
            }
        }
    };
    // Adaptive: one ray per pixel first; the other samples - 1 only where a pixel differs from
    // a neighbour by more than 2 % of the display range (edges, penumbras, detail in the
    // water), which is a third to a half of a typical frame. The second pass reads only the
    // first one's results, so the image stays the same at any thread count.
    std::vector<V> first(size_t(W) * size_t(H)), display(first.size());
    std::vector<float> vis(first.size());
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 2), [&](const tbb::blocked_range<int>& rows) {
        std::vector<Sample> todo;
        std::vector<V> light;
        std::vector<float> seen;
        for (int y = rows.begin(); y < rows.end(); ++y) {
            todo.clear();
            for (int x = 0; x < W; ++x) todo.push_back({x, 0});
            trace_row(y, todo, light, &seen, true);
            for (int x = 0; x < W; ++x) {
                const size_t p = size_t(y) * size_t(W) + size_t(x);
                first[p] = light[size_t(x)];
                vis[p] = seen[size_t(x)];
            }
        }
    });
    // Penumbrae: where the one sun ray of the first pass reached a directly seen surface in
    // one pixel and not (or less) in another within two pixels, that pixel's sample is traced
    // again with the sun's disk sampled (the same camera ray). One ray a point left the shadows'
    // edges as grain; this costs the pixels near a shadow's edge only, and the refinement below
    // then has less noise to chase.
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 2), [&](const tbb::blocked_range<int>& rows) {
        std::vector<Sample> todo;
        std::vector<V> light;
        for (int y = rows.begin(); y < rows.end(); ++y) {
            todo.clear();
            for (int x = 0; x < W; ++x) {
                const float v = vis[size_t(y) * size_t(W) + size_t(x)];
                if (v < 0) continue;
                bool edge = false;
                for (int oy = -1; oy <= 1 && !edge; ++oy)
                    for (int ox = -1; ox <= 1; ++ox) {
                        const int nx = x + ox, ny = y + oy;
                        if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
                        const float w = vis[size_t(ny) * size_t(W) + size_t(nx)];
                        if (w >= 0 && std::abs(w - v) > 0.05f) { edge = true; break; }
                    }
                if (edge) todo.push_back({x, 0, true});
            }
            trace_row(y, todo, light, nullptr, true, true);
            for (size_t q = 0; q < todo.size(); ++q) {
                const size_t p = size_t(y) * size_t(W) + size_t(todo[q].x);
                first[p] = light[q];
            }
            for (int x = 0; x < W; ++x) {
                const size_t p = size_t(y) * size_t(W) + size_t(x);
                display[p] = {aces(first[p].x), aces(first[p].y), aces(first[p].z)};
            }
        }
    });
    Image img(W, H);
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 2), [&](const tbb::blocked_range<int>& rows) {
        std::vector<Sample> todo;
        std::vector<V> light;
        std::vector<V> sum(static_cast<size_t>(W));
        std::vector<uint8_t> refined(static_cast<size_t>(W));
        for (int y = rows.begin(); y < rows.end(); ++y) {
            todo.clear();
            for (int x = 0; x < W; ++x) {
                const size_t p = size_t(y) * size_t(W) + size_t(x);
                bool refine = false;
                for (const auto& [ox, oy] : {std::pair{-1, 0}, std::pair{1, 0}, std::pair{0, -1}, std::pair{0, 1}}) {
                    const int nx = x + ox, ny = y + oy;
                    if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
                    const V d = display[p] - display[size_t(ny) * size_t(W) + size_t(nx)];
                    refine = refine || std::max({std::abs(d.x), std::abs(d.y), std::abs(d.z)}) > 0.03f;
                }
                refined[size_t(x)] = refine && spp > 1;
                if (refined[size_t(x)])
                    for (int s = 1; s < spp; ++s) todo.push_back({x, s});
            }
            trace_row(y, todo, light, nullptr, false, true);
            // Each pixel's samples summed in the order 0, 1, ..., spp - 1.
            for (int x = 0; x < W; ++x) sum[size_t(x)] = first[size_t(y) * size_t(W) + size_t(x)];
            for (size_t n = 0; n < todo.size(); ++n) sum[size_t(todo[n].x)] += light[n];
            for (int x = 0; x < W; ++x) {
                V c = sum[size_t(x)];
                if (refined[size_t(x)]) c = c / float(spp);
                img.set(x, y, {to_srgb8(c.x), to_srgb8(c.y), to_srgb8(c.z)});
            }
        }
    });
    // A ray Embree refused (a packet width it was built without) would read as a miss: say so.
    if (const RTCError e = rtcGetDeviceError(I.device); e != RTC_ERROR_NONE)
        throw std::runtime_error("Embree failed to trace the preview (error " + std::to_string(int(e)) + ")");
    return img;
}

}  // namespace flipsim::render
