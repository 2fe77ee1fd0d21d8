#include "io/output.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "flipsim/core/error.h"

namespace flipsim::io {

namespace fs = std::filesystem;

void prepare_output_dir(const std::string& dir) {
    std::error_code ec;
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
        throw InputError(dir, "", "cannot use as output folder: it exists and is not a folder");
    fs::create_directories(dir, ec);
    if (ec) throw InputError(dir, "", "cannot create output folder: " + ec.message());
    const fs::path probe = fs::path(dir) / ".flipsim_write_test.tmp";
    {
        std::ofstream f(probe, std::ios::binary);
        if (!f || !(f << "x") || !(f.flush()))
            throw InputError(dir, "", "cannot write to output folder: permission denied");
    }
    fs::remove(probe, ec);
}

void write_file_atomic(const std::string& path, const std::string& bytes) {
    AtomicFile f(path);
    f.write(bytes.data(), bytes.size());
    f.commit();
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)), tmp_(path_ + ".tmp") {
    // stdio rather than iostreams: errno then says why a write failed (a full disk, a limit).
    f_ = std::fopen(tmp_.c_str(), "wb");
    if (!f_) {
        const int why = errno;  // before any allocation below may change it
        throw WriteError("cannot write '" + path_ + "': " + std::strerror(why));
    }
}

AtomicFile::~AtomicFile() {
    if (f_) {
        std::fclose(f_);
        std::remove(tmp_.c_str());
    }
}

void AtomicFile::fail(int why) {
    std::fclose(f_);
    f_ = nullptr;
    std::remove(tmp_.c_str());
    throw WriteError("cannot write '" + path_ + "': " + std::strerror(why));
}

void AtomicFile::write(const char* data, size_t n) {
    if (n > 0 && std::fwrite(data, 1, n, f_) != n) fail(errno);
}

void AtomicFile::commit() {
    if (std::fflush(f_) != 0) fail(errno);
    std::FILE* f = f_;
    f_ = nullptr;
    if (std::fclose(f) != 0) {
        const int why = errno;
        std::remove(tmp_.c_str());
        throw WriteError("cannot write '" + path_ + "': " + std::strerror(why));
    }
    rename_into_place(tmp_, path_);
}

void rename_into_place(const std::string& tmp, const std::string& path) {
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) {
        std::remove(tmp.c_str());
        throw WriteError("cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
    }
}

std::string StatsCsv::header() {
    std::string h = "frame,time,substeps,particles,fluid_cells,liquid_volume,kinetic_energy,max_speed,"
                    "max_divergence,pressure_iterations,pressure_residual,wall_seconds";
    for (int s = 0; s < kFirstStatsStages; ++s) h += ",ms_" + std::string(stage_name(Stage(s)));
    h += ",pushed_particles,removed_particles,particles_in_solids,reseeded_particles,thinned_particles,ms_density_control,ms_surface,ms_preview,pressure_converged,runaway_particles";
    // Added later, after every earlier column (scripts read columns by name or position).
    h += ",emitted_particles,drained_particles,emitted_volume,drained_volume,inflow_volume,outflow_volume";
    for (int s = kFirstStatsStages; s < kStageCount; ++s) h += ",ms_" + std::string(stage_name(Stage(s)));
    h += ",viscosity_iterations";
    h += ",whitewater_spray,whitewater_foam,whitewater_bubbles,ms_whitewater";
    return h + "\n";
}

StatsCsv::StatsCsv() : text_(header()) {}

StatsCsv::StatsCsv(std::string text, const std::string& where) : text_(std::move(text)) {
    if (text_.compare(0, header().size(), header()) != 0)
        throw InputError(where, "", "its stats.csv has other columns than this flipsim writes; run again instead of resuming");
}

void StatsCsv::add(const FrameStats& f) {
    std::ostringstream o;
    o.precision(9);
    o << f.frame << ',' << f.time << ',' << f.substeps << ',' << f.particles << ',' << f.fluid_cells << ','
      << f.liquid_volume << ',' << f.kinetic_energy << ',' << f.max_speed << ',' << f.max_divergence << ','
      << f.pressure_iterations << ',' << f.pressure_residual << ',' << f.wall_seconds;
    o.precision(6);
    for (int s = 0; s < kFirstStatsStages; ++s) o << ',' << f.ms.ms[size_t(s)];
    o << ',' << f.pushed << ',' << f.removed << ',' << f.inside_solids << ',' << f.reseeded << ',' << f.thinned << ',' << f.ms_density_control << ',' << f.ms_surface << ',' << f.ms_preview << ',' << (f.pressure_converged ? 1 : 0) << ',' << f.runaway;
    const double pv = f.particle_volume;
    o.precision(9);
    o << ',' << f.emitted << ',' << f.drained << ',' << double(f.emitted) * pv << ',' << double(f.drained) * pv << ','
      << double(f.inflow) * pv << ',' << double(f.removed) * pv;
    o.precision(6);
    for (int s = kFirstStatsStages; s < kStageCount; ++s) o << ',' << f.ms.ms[size_t(s)];
    o << ',' << f.viscosity_iterations;
    o << ',' << f.whitewater_spray << ',' << f.whitewater_foam << ',' << f.whitewater_bubbles << ',' << f.ms_whitewater << '\n';
    text_ += o.str();
}

std::string frame_file_name(const std::string& folder, int frame, const std::string& ext) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%04d", frame);
    return folder + "/frame_" + buf + "." + ext;
}

std::string particle_frame_name(int frame) { return frame_file_name("particles", frame, "ply"); }
std::string particle_frame_name(int frame, ParticleFormat format) {
    return frame_file_name("particles", frame, std::string(to_string(format)));
}

std::string bodies_csv_header() { return "frame,time,body,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz\n"; }

std::string bodies_csv_rows(int frame, double time, const std::vector<BodyRow>& bodies) {
    std::string out;
    char line[640];
    for (const BodyRow& b : bodies) {
        const RigidBodyState& s = b.state;
        // %.17g: the preview that `flipsim render` draws from this file is the run's, bit for bit.
        std::snprintf(line, sizeof line,
                      "%d,%.17g,%zu,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", frame,
                      time, b.obstacle, s.x.x, s.x.y, s.x.z, s.q.w, s.q.x, s.q.y, s.q.z, s.v.x, s.v.y, s.v.z, s.w.x, s.w.y,
                      s.w.z);
        out += line;
    }
    return out;
}

std::map<int, std::vector<BodyRow>> read_bodies_csv(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw InputError(path, "", "missing or unreadable; expected the bodies.csv that flipsim run writes for rigid bodies");
    std::string line;
    std::getline(in, line);
    if (line + "\n" != bodies_csv_header())
        throw InputError(path, "1", "expected the header " + bodies_csv_header().substr(0, bodies_csv_header().size() - 1));
    std::map<int, std::vector<BodyRow>> rows;
    for (int n = 2; std::getline(in, line); ++n) {
        if (line.empty()) continue;
        double v[16];
        int count = 0;
        const char* c = line.c_str();
        while (count < 16) {
            char* end = nullptr;
            errno = 0;
            v[count] = std::strtod(c, &end);
            if (end == c || !std::isfinite(v[count])) break;
            ++count;
            c = end;
            if (*c != ',') break;
            ++c;
        }
        if (count != 16 || *c != '\0')
            throw InputError(path, std::to_string(n), "expected 16 comma-separated numbers (frame,time,body,x,...,wz)");
        if (v[0] != std::floor(v[0]) || v[0] < 0 || v[0] > 1e9 || v[2] != std::floor(v[2]) || v[2] < 0 || v[2] > 1e9)
            throw InputError(path, std::to_string(n), "expected whole numbers for frame and body, got " + line.substr(0, 40));
        BodyRow b;
        b.obstacle = size_t(v[2]);
        b.state = {v[1], {v[3], v[4], v[5]}, {v[6], v[7], v[8], v[9]}, {v[10], v[11], v[12]}, {v[13], v[14], v[15]}};
        rows[int(v[0])].push_back(b);
    }
    return rows;
}

}  // namespace flipsim::io
