#include "io/output.h"

#include <cerrno>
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
    const std::string tmp = path + ".tmp";
    // stdio rather than iostreams: errno then says why a write failed (a full disk, a limit).
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) {
        const int why = errno;  // before any allocation below may change it
        throw WriteError("cannot write '" + path + "': " + std::strerror(why));
    }
    const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size() && std::fflush(f) == 0;
    const int why = errno;
    const bool closed = std::fclose(f) == 0;
    if (!written || !closed) {
        const int reason = written ? errno : why;
        std::remove(tmp.c_str());
        throw WriteError("cannot write '" + path + "': " + std::strerror(reason));
    }
    rename_into_place(tmp, path);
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
    o << ',' << f.viscosity_iterations << '\n';
    text_ += o.str();
}

std::string frame_file_name(const std::string& folder, int frame, const std::string& ext) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%04d", frame);
    return folder + "/frame_" + buf + "." + ext;
}

std::string particle_frame_name(int frame) { return frame_file_name("particles", frame, "ply"); }

std::string bodies_csv_header() { return "frame,time,body,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz\n"; }

std::string bodies_csv_rows(int frame, double time, const std::vector<BodyRow>& bodies) {
    std::string out;
    char line[512];
    for (const BodyRow& b : bodies) {
        const RigidBodyState& s = b.state;
        std::snprintf(line, sizeof line, "%d,%.9g,%zu,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", frame, time,
                      b.obstacle, s.x.x, s.x.y, s.x.z, s.q.w, s.q.x, s.q.y, s.q.z, s.v.x, s.v.y, s.v.z, s.w.x, s.w.y, s.w.z);
        out += line;
    }
    return out;
}

}  // namespace flipsim::io
