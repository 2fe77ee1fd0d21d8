#include "io/checkpoint.h"

#include <algorithm>
#include <bit>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "flipsim/core/error.h"
#include "io/input_file.h"
#include "io/output.h"
#include "io/scene_json.h"

namespace flipsim::io {

static_assert(std::endian::native == std::endian::little, "checkpoints assume a little-endian host");

namespace {

constexpr char kMagic[] = "FLIPSIM CHECKPOINT\n";
constexpr uint64_t kFnvBasis = 1469598103934665603ull;

/// FNV-1a 64 of n more bytes, from the hash of those before.
uint64_t checkpoint_checksum_continue(uint64_t h, const char* p, size_t n) {
    for (size_t i = 0; i < n; ++i) {
        h ^= uint8_t(p[i]);
        h *= 1099511628211ull;
    }
    return h;
}


/// The checkpoint's bytes, with their FNV-1a checksum kept as they go, into a string or
/// (given a file) out to it in pieces: large arrays straight from the state, the small fields
/// through a 1 MiB buffer.
class Writer {
  public:
    explicit Writer(AtomicFile* file = nullptr) : file_(file) {}
    template <class T>
    void put(const T& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        emit(reinterpret_cast<const char*>(&v), sizeof v);
    }
    template <class T>
    void array(const T* data, size_t n) {
        put(uint64_t(n));
        if (n > 0) emit(reinterpret_cast<const char*>(data), n * sizeof(T));
    }
    void text(const std::string& s) { array(s.data(), s.size()); }
    void literal(const char* p, size_t n) { emit(p, n); }
    /// The checksum of everything so far, itself not summed, and the last bytes out.
    void finish() {
        const uint64_t sum = hash_;
        raw(reinterpret_cast<const char*>(&sum), sizeof sum);
        flush();
    }
    std::string& bytes() { return out_; }

  private:
    static constexpr size_t kDirect = size_t(1) << 20;
    void emit(const char* p, size_t n) {
        hash_ = checkpoint_checksum_continue(hash_, p, n);
        raw(p, n);
    }
    void raw(const char* p, size_t n) {
        if (!file_) {
            out_.append(p, n);
        } else if (n >= kDirect) {
            flush();
            file_->write(p, n);
        } else {
            out_.append(p, n);
            if (out_.size() >= kDirect) flush();
        }
    }
    void flush() {
        if (file_ && !out_.empty()) {
            file_->write(out_.data(), out_.size());
            out_.clear();
        }
    }
    AtomicFile* file_;
    std::string out_;
    uint64_t hash_ = kFnvBasis;
};

class Reader {
  public:
    Reader(const std::string& bytes, const std::string& path) : b_(bytes), path_(path) {}
    template <class T>
    T get() {
        T v;
        need(sizeof v);
        std::memcpy(&v, b_.data() + at_, sizeof v);
        at_ += sizeof v;
        return v;
    }
    template <class T>
    std::vector<T> array() {
        const uint64_t n = get<uint64_t>();
        if (n > (b_.size() - at_) / sizeof(T)) fail("a section is longer than the file");
        std::vector<T> v(n);
        if (n > 0) std::memcpy(v.data(), b_.data() + at_, n * sizeof(T));
        at_ += n * sizeof(T);
        return v;
    }
    /// An array that must hold exactly the cells of an n grid, into `a`; `what` names it.
    template <class T>
    void grid(Array3<T>& a, Index3 n, const std::string& what) {
        const std::vector<T> v = array<T>();
        if (v.size() != n.count()) fail(what + " does not match its grid");
        a.resize(n);
        std::copy(v.begin(), v.end(), a.data());
    }
    std::string text() {
        const std::vector<char> c = array<char>();
        return std::string(c.begin(), c.end());
    }
    [[noreturn]] void fail(const std::string& what) const { throw InputError(path_, "", "not a usable checkpoint: " + what); }
    size_t left() const { return b_.size() - at_; }

  private:
    void need(size_t n) const {
        if (n > b_.size() - at_) fail("it ends early");
    }
    const std::string& b_;
    std::string path_;
    size_t at_ = 0;
};

}  // namespace

uint64_t checkpoint_checksum(const char* p, size_t n) { return checkpoint_checksum_continue(kFnvBasis, p, n); }

std::string checkpoint_scene_key(const Scene& scene) {
    nlohmann::ordered_json j = nlohmann::ordered_json::parse(scene_to_json(scene));
    const double fps = j["output"]["fps"].get<double>();
    j["output"] = {{"fps", fps}};
    // What to do with runaway particles may change on resume: it is how a guard is answered.
    j["solver"].erase("runaway");
    return j.dump(1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

namespace {

void encode_into(Writer& w, const Checkpoint& c) {
    w.literal(kMagic, sizeof kMagic - 1);
    FLIPSIM_CHECK(c.version >= 4 || c.state.bodies.empty(), "an older checkpoint version cannot hold rigid bodies");
    FLIPSIM_CHECK(c.version >= 3 || (c.version == 2 && c.state.particles.attributes() == 0) ||
                      (c.version == 1 && !c.state.particles.affine_enabled() && c.state.particles.attributes() == 0),
                  "an older checkpoint version cannot hold these particles");
    w.put(c.version);
    w.text(c.scene_key);
    w.text(c.stats_csv);
    const SimulationState& s = c.state;
    w.put(int32_t(s.frame));
    w.put(s.time);
    w.put(s.volume_target);
    w.put(s.solids_t0);
    w.put(s.solids_dt);
    w.put(uint64_t(s.particles.size()));
    for (int ch = 0; ch < Particles::kChannels; ++ch)
        FLIPSIM_CHECK(s.particles.channel(ch).size() == s.particles.size(), "a checkpoint of particles with a channel missing");
    for (int ch = 0; ch < Particles::kChannels; ++ch) w.array(s.particles.channel(ch).data(), s.particles.size());
    const Index3 n = s.surface.size();
    w.put(int32_t(n.x)); w.put(int32_t(n.y)); w.put(int32_t(n.z));
    w.array(s.surface.span().data(), s.surface.span().size());
    w.array(s.pressure_last.data(), s.pressure_last.size());
    w.array(s.pressure_prev.data(), s.pressure_prev.size());
    w.put(int32_t(s.pressure_history_n.x)); w.put(int32_t(s.pressure_history_n.y)); w.put(int32_t(s.pressure_history_n.z));
    const int affine = s.particles.affine_enabled() ? Particles::kAffineChannels : 0;
    if (c.version >= 2) w.put(uint32_t(affine));
    for (int ch = 0; ch < affine; ++ch) w.array(s.particles.affine[ch].data(), s.particles.size());
    if (c.version >= 3) {
        // Version 3: the attributes (a mask, then each array in for_each_array's order) and the
        // next particle id.
        const Particles& p = s.particles;
        w.put(p.attributes());
        if (p.has(kAttrAge)) w.array(p.age.data(), p.size());
        if (p.has(kAttrId)) w.array(p.id.data(), p.size());
        if (p.has(kAttrSource)) w.array(p.source.data(), p.size());
        if (p.has(kAttrColor))
            for (const std::vector<float>& col : p.color) w.array(col.data(), p.size());
        w.put(s.next_id);
    }
    if (c.version >= 4) {
        // Version 4: the rigid bodies (obstacle index, then t0, x, q, v, w).
        w.put(uint32_t(s.bodies.size()));
        for (const BodyRow& b : s.bodies) {
            w.put(uint32_t(b.obstacle));
            const RigidBodyState& q = b.state;
            for (double v : {q.t0, q.x.x, q.x.y, q.x.z, q.q.w, q.q.x, q.q.y, q.q.z, q.v.x, q.v.y, q.v.z, q.w.x, q.w.y, q.w.z}) w.put(v);
        }
        w.text(c.bodies_csv);
    }
    FLIPSIM_CHECK(c.version >= 5 || s.band.count() == 0, "an older checkpoint version cannot hold a narrow band");
    if (c.version >= 5) {
        // Version 5: the narrow band (0, or 1 then each cell's band bits, the carried u, v, w,
        // the band's interior surface and its attribute fields: a count, then each).
        const bool band = s.band.count() != 0;
        w.put(uint32_t(band));
        if (band) {
            w.array(s.band.data(), s.band.count());
            for (int a = 0; a < 3; ++a) w.array(s.carried[a].data(), s.carried[a].count());
            w.array(s.deep_phi.data(), s.deep_phi.count());
            w.put(uint32_t(s.band_attributes.size()));
            for (const Array3<float>& f : s.band_attributes) w.array(f.data(), f.count());
        }
    }
    // Version 6: the volume the tracked surface holds (an older one measures it on resume) and
    // whether it is still the sources' own, not yet held to the seeded particles.
    if (c.version >= 6) {
        w.put(s.tracked_target);
        w.put(uint8_t(s.surface_seeded));
    }
    w.finish();
}

}  // namespace

std::string encode_checkpoint(const Checkpoint& c) {
    Writer w;
    encode_into(w, c);
    return std::move(w.bytes());
}

void write_checkpoint_file(const std::string& path, const Checkpoint& c) {
    AtomicFile f(path);
    Writer w(&f);
    encode_into(w, c);
    f.commit();
}

Checkpoint read_checkpoint(const std::string& path) {
    std::ifstream in(path, std::ios::binary | std::ios::ate);
    if (!in) throw InputError(path, "", cannot_open("checkpoint"));
    // Read straight into one buffer of the file's size: through a string stream the bytes were
    // held up to three times (its doubling buffer and the copy str() returns) beside the state
    // decoded from them (1.2 GB of file at 256³; a resume's peak there is still the scene's
    // seeding, 3.9 GB, before the state replaces it).
    const std::streamoff size = in.tellg();
    if (size < 0) throw InputError(path, "", "cannot read checkpoint");
    std::string bytes(size_t(size), '\0');
    in.seekg(0);
    if (!in.read(bytes.data(), size)) throw InputError(path, "", "cannot read checkpoint: it ends after " + std::to_string(in.gcount()) + " of " + std::to_string(size) + " bytes");
    return decode_checkpoint(bytes, path);
}

Checkpoint decode_checkpoint(const std::string& bytes, const std::string& path) {
    Reader r(bytes, path);
    if (bytes.compare(0, sizeof kMagic - 1, kMagic) != 0) r.fail("it does not start as a flipsim checkpoint");
    if (bytes.size() < sizeof kMagic - 1 + 4 + 8) r.fail("it ends early");
    uint64_t stored = 0;
    std::memcpy(&stored, bytes.data() + bytes.size() - 8, 8);
    uint32_t version = 0;
    std::memcpy(&version, bytes.data() + sizeof kMagic - 1, 4);
    if (version < 1 || version > kCheckpointVersion)
        throw InputError(path, "", "checkpoint format version " + std::to_string(version) + ", but this flipsim reads versions 1 to " +
                                       std::to_string(kCheckpointVersion) + "; resume it with the flipsim that wrote it, or run again");
    if (checkpoint_checksum(bytes.data(), bytes.size() - 8) != stored) r.fail("its checksum does not match (cut short or altered)");
    for (size_t i = 0; i < sizeof kMagic - 1; ++i) r.get<char>();
    r.get<uint32_t>();
    Checkpoint c;
    c.version = version;
    c.scene_key = r.text();
    c.stats_csv = r.text();
    SimulationState& s = c.state;
    s.frame = r.get<int32_t>();
    s.time = r.get<double>();
    s.volume_target = r.get<double>();
    s.solids_t0 = r.get<double>();
    s.solids_dt = r.get<double>();
    const uint64_t np = r.get<uint64_t>();
    for (int ch = 0; ch < Particles::kChannels; ++ch) {
        std::vector<float> v = r.array<float>();
        if (v.size() != np) r.fail("its particle channels differ in length");
        s.particles.channel(ch) = std::move(v);
    }
    Index3 n;
    n.x = r.get<int32_t>(); n.y = r.get<int32_t>(); n.z = r.get<int32_t>();
    const std::vector<float> surf = r.array<float>();
    if (n.x < 0 || n.y < 0 || n.z < 0 || surf.size() != n.count()) r.fail("its tracked surface does not match its grid");
    s.surface.resize(n);
    std::copy(surf.begin(), surf.end(), s.surface.span().begin());
    s.pressure_last = r.array<float>();
    s.pressure_prev = r.array<float>();
    s.pressure_history_n.x = r.get<int32_t>(); s.pressure_history_n.y = r.get<int32_t>(); s.pressure_history_n.z = r.get<int32_t>();
    if (version >= 2) {
        const uint32_t affine = r.get<uint32_t>();
        if (affine != 0 && affine != uint32_t(Particles::kAffineChannels)) r.fail("its particles have " + std::to_string(affine) + " affine channels, expected 0 or 9");
        if (affine) {
            s.particles.set_affine(true);
            for (int ch = 0; ch < Particles::kAffineChannels; ++ch) {
                std::vector<float> v = r.array<float>();
                if (v.size() != np) r.fail("its particle channels differ in length");
                s.particles.affine[ch] = std::move(v);
            }
        }
    }
    if (version >= 3) {
        const uint32_t mask = r.get<uint32_t>();
        if (mask & ~uint32_t(kAttrAge | kAttrId | kAttrSource | kAttrColor)) r.fail("its particles have unknown attributes");
        Particles& p = s.particles;
        p.set_attributes(mask);
        auto read = [&](auto& a) {
            auto v = r.array<typename std::decay_t<decltype(a)>::value_type>();
            if (v.size() != np) r.fail("its particle attributes differ in length");
            a = std::move(v);
        };
        if (p.has(kAttrAge)) read(p.age);
        if (p.has(kAttrId)) read(p.id);
        if (p.has(kAttrSource)) read(p.source);
        if (p.has(kAttrColor))
            for (std::vector<float>& col : p.color) read(col);
        s.next_id = r.get<uint32_t>();
    }
    if (version >= 4) {
        const uint32_t count = r.get<uint32_t>();
        if (size_t(count) * (4 + 14 * 8) > r.left()) r.fail("its body count does not fit its size");
        for (uint32_t i = 0; i < count; ++i) {
            BodyRow b;
            b.obstacle = r.get<uint32_t>();
            RigidBodyState& q = b.state;
            for (double* v : {&q.t0, &q.x.x, &q.x.y, &q.x.z, &q.q.w, &q.q.x, &q.q.y, &q.q.z, &q.v.x, &q.v.y, &q.v.z, &q.w.x, &q.w.y, &q.w.z})
                *v = r.get<double>();
            s.bodies.push_back(b);
        }
        c.bodies_csv = r.text();
    }
    if (version >= 5 && r.get<uint32_t>() != 0) {
        r.grid(s.band, n, "its narrow band");
        for (int a = 0; a < 3; ++a) {
            Index3 faces = n;
            faces[a] += 1;
            r.grid(s.carried[a], faces, "its carried velocity");
        }
        r.grid(s.deep_phi, n, "its narrow band");
        const uint32_t fields = r.get<uint32_t>();
        if (fields > 5) r.fail("its narrow band carries " + std::to_string(fields) + " attribute fields, at most 5");
        s.band_attributes.resize(fields);
        for (Array3<float>& f : s.band_attributes) r.grid(f, n, "its narrow band");
    }
    if (version >= 6) {
        s.tracked_target = r.get<double>();
        const uint8_t seeded = r.get<uint8_t>();
        if (seeded > 1) r.fail("its tracked surface's seeding flag is " + std::to_string(seeded) + ", expected 0 or 1");
        s.surface_seeded = seeded != 0;
    }
    if (r.left() != 8) r.fail("it has bytes after its last section");
    return c;
}

std::string checkpoint_name(int frame) { return frame_file_name("checkpoint", frame, "ckpt"); }

std::vector<int> checkpoint_frames(const std::string& out_dir) {
    namespace fs = std::filesystem;
    std::vector<int> frames;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(fs::path(out_dir) / "checkpoint", ec)) {
        const std::string name = e.path().filename().string();
        int f = -1;
        char tail[8] = {};
        if (std::sscanf(name.c_str(), "frame_%d.ck%7s", &f, tail) == 2 && std::string(tail) == "pt" && f >= 0 &&
            name == fs::path(checkpoint_name(f)).filename().string())
            frames.push_back(f);
    }
    std::sort(frames.begin(), frames.end());
    return frames;
}

}  // namespace flipsim::io
