#include "dieselmpc/identify/grid_identify.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "dieselmpc/lpv/lpv_file.hpp"

namespace dieselmpc::identify {

namespace hm = hierarchicalmpc;

Baseline provisional_baseline() {
  Baseline b;
  b.N_e_rpm = {500, 700, 900, 1100, 1300, 1500, 1700, 1850, 2000};
  b.w_inj_mg = {1, 25, 50, 75, 100, 125, 150, 175, 200, 225, 250};
  b.positions = [](double, double) { return std::pair{kProvisionalEgr_pct, kProvisionalVgt_pct}; };
  char s[160];
  std::snprintf(s, sizeof s, "provisional (calibration grid defaults, constant EGR %g %%, VGT %g %% open)",
                kProvisionalEgr_pct, kProvisionalVgt_pct);
  b.source = s;
  return b;
}

int GridResult::failed() const {
  int n = 0;
  for (const auto& p : points) n += p.ok ? 0 : 1;
  return n;
}

std::vector<std::string> GridResult::warnings() const {
  std::vector<std::string> w;
  char b[256];
  for (const auto& p : points) {
    if (!p.ok) {
      w.push_back("FAILED " + p.error);
      continue;
    }
    if (p.emissions.unstable || p.airpath.unstable) {
      std::snprintf(b, sizeof b, "UNSTABLE %s: spectral radius emissions %.4f, airpath %.4f", describe(p.op).c_str(),
                    p.emissions.spectral_radius, p.airpath.spectral_radius);
      w.push_back(b);
    }
    if (p.emissions.stabilized || p.airpath.stabilized) {
      std::snprintf(b, sizeof b, "STABILIZED %s: unconstrained spectral radius emissions %.4f, airpath %.4f, now %.4f, %.4f",
                    describe(p.op).c_str(), p.emissions.spectral_radius_unconstrained,
                    p.airpath.spectral_radius_unconstrained, p.emissions.spectral_radius, p.airpath.spectral_radius);
      w.push_back(b);
    }
    if (p.emissions.ill_conditioned || p.airpath.ill_conditioned) {
      std::snprintf(b, sizeof b, "ILL-CONDITIONED %s: regressor condition emissions %.4g (rank %d), airpath %.4g (rank %d)",
                    describe(p.op).c_str(), p.emissions.condition, p.emissions.rank, p.airpath.condition,
                    p.airpath.rank);
      w.push_back(b);
    }
    for (const auto& n : p.emissions.notes) w.push_back("NOTE " + describe(p.op) + ": emissions " + n);
    for (const auto& n : p.airpath.notes) w.push_back("NOTE " + describe(p.op) + ": airpath " + n);
    for (const auto& n : p.plant_notes) w.push_back("NOTE " + describe(p.op) + ": plant " + n);
  }
  return w;
}

PointResult fit_point(const OperatingPoint& op, const PointRecord& rec, const LsOptions& ls) {
  PointResult r;
  r.op = op;
  try {
    r.airpath = fit_airpath(rec.airpath, ls);
    LsOptions le = ls;
    if (ls.emissions_no_slower_than_airpath) {
      const double samples_per_em = static_cast<double>(rec.airpath.z.rows() - 1) / static_cast<double>(rec.emissions.x.rows() - 1);
      le.max_spectral_radius = std::min(ls.max_spectral_radius, std::pow(r.airpath.spectral_radius, samples_per_em));
    }
    r.emissions = fit_emissions(rec.emissions, le);
    r.lambda_ss = rec.emissions.lambda_ss;
    r.ok = true;
  } catch (const std::exception& e) {
    r.error = describe(op) + ": fit: " + e.what();
  }
  r.wall_s = rec.wall_s;
  r.plant_notes = rec.notes;
  return r;
}

GridResult identify_grid(const GridConfig& cfg) {
  const auto t0 = std::chrono::steady_clock::now();
  const Baseline& bl = cfg.baseline;
  if (bl.N_e_rpm.empty() || bl.w_inj_mg.empty() || !bl.positions)
    throw std::invalid_argument("identify: the baseline has no grid or no positions");
  validate(cfg.excitation);
  GridResult out;
  out.table = hm::LpvTable(bl.N_e_rpm, bl.w_inj_mg);
  out.table.command = cfg.command;
  out.table.sample_time_emissions_s = cfg.excitation.ts_emissions_s;
  out.table.sample_time_airpath_s = cfg.excitation.ts_airpath_s;
  const int nf = static_cast<int>(bl.w_inj_mg.size()), ns = static_cast<int>(bl.N_e_rpm.size());

  std::vector<OperatingPoint> ops;
  auto make = [&](int i, int j) {
    if (i < 0 || i >= ns || j < 0 || j >= nf)
      throw std::invalid_argument("identify: point (" + std::to_string(i) + ", " + std::to_string(j) +
                                  ") is outside the " + std::to_string(ns) + " x " + std::to_string(nf) + " grid");
    OperatingPoint op;
    op.i = i;
    op.j = j;
    op.N_e_rpm = bl.N_e_rpm[i];
    op.w_inj_mg = bl.w_inj_mg[j];
    std::tie(op.u_egr_pct, op.u_vgt_pct) = bl.positions(op.N_e_rpm, op.w_inj_mg);
    return op;
  };
  if (cfg.only.empty())
    for (int i = 0; i < ns; ++i)
      for (int j = 0; j < nf; ++j) ops.push_back(make(i, j));
  else
    for (auto [i, j] : cfg.only) ops.push_back(make(i, j));

  const master::System sys = build_identification_system(cfg.system);
  out.points.resize(ops.size());
  std::atomic<std::size_t> next{0};
  std::mutex progress_mutex;
  std::atomic<std::size_t> done{0};
  auto worker = [&]() {
    for (std::size_t k = next++; k < ops.size(); k = next++) {
      PointResult r;
      try {
        const PointRecord rec = run_point(sys, cfg.system, ops[k], cfg.excitation);
        r = fit_point(ops[k], rec, cfg.ls);
      } catch (const std::exception& e) {
        r.op = ops[k];
        r.ok = false;
        r.error = e.what();
      }
      out.points[k] = std::move(r);
      const std::size_t d = ++done;
      if (cfg.progress) {
        const auto& p = out.points[k];
        char b[320];
        if (p.ok)
          std::snprintf(b, sizeof b, "[%zu/%zu] %s: rho %.3f / %.3f, cond %.3g / %.3g, %.2f s", d, ops.size(),
                        describe(p.op).c_str(), p.emissions.spectral_radius, p.airpath.spectral_radius,
                        p.emissions.condition, p.airpath.condition, p.wall_s);
        else
          std::snprintf(b, sizeof b, "[%zu/%zu] FAILED %s", d, ops.size(), p.error.c_str());
        std::lock_guard<std::mutex> lock(progress_mutex);
        cfg.progress(b);
      }
    }
  };
  const int nt = std::max(1, std::min<int>(cfg.threads, static_cast<int>(ops.size())));
  out.threads = nt;
  {
    std::vector<std::thread> pool;
    for (int t = 1; t < nt; ++t) pool.emplace_back(worker);
    worker();
    for (auto& t : pool) t.join();
  }

  // Into the table. A failed point holds the models of the nearest identified point (grid-index distance),
  // so the controller still gets a complete table, and the point is reported FAILED (and the command fails).
  auto put = [&](hm::LpvPoint& dst, const PointResult& src) {
    dst.emissions = src.emissions.model;
    dst.airpath = src.airpath.model;
    dst.fit.emissions_rms = src.emissions.rms;
    dst.fit.airpath_rms = src.airpath.rms;
  };
  for (const auto& p : out.points)
    if (p.ok) put(out.table.point(p.op.i, p.op.j), p);
  for (auto& p : out.points) {
    if (p.ok) continue;
    const PointResult* best = nullptr;
    double bd = std::numeric_limits<double>::infinity();
    for (const auto& q : out.points)
      if (q.ok) {
        const double d = std::hypot(q.op.i - p.op.i, q.op.j - p.op.j);
        if (d < bd) { bd = d; best = &q; }
      }
    if (best) {
      put(out.table.point(p.op.i, p.op.j), *best);
      p.filled_from = std::pair{best->op.i, best->op.j};
    }
  }
  // With `only`, the points not requested keep zero models (σ = 1): such a table is for tests and
  // reproducibility checks, and its report block lists only the points identified.
  out.table.update_spectral_radii();
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

const PointResult& table_source(const GridResult& r, const PointResult& p) {
  const PointResult* src = &p;
  if (!p.ok && p.filled_from)
    for (const auto& q : r.points)
      if (q.op.i == p.filled_from->first && q.op.j == p.filled_from->second) src = &q;
  return *src;
}

void attach_soot_lambda(GridResult& r, const hm::SootLambdaCurve& curve) {
  for (const auto& p : r.points) {
    if (!p.ok && !p.filled_from) continue;
    const PointResult* src = &table_source(r, p);
    if (!(src->lambda_ss > 0))
      throw std::invalid_argument(describe(src->op) + ": no lambda_O at the steady state (the plant has no lambda_O output; "
                                  "map it with --map lambda_O=<name>, or --no-soot-lambda)");
    r.table.point(p.op.i, p.op.j).emissions.lambda_ss = src->lambda_ss;
  }
  r.table.soot_lambda = std::make_shared<const hm::SootLambdaCurve>(curve);
  r.table.validate();
}

std::string report_path(const std::string& p) {
  if (p.empty()) return p;
  std::error_code ec;
  const std::filesystem::path abs = std::filesystem::absolute(p, ec);
  if (ec) return p;
  const std::filesystem::path rel = abs.lexically_normal().lexically_proximate(std::filesystem::current_path(ec));
  if (ec || rel.empty() || *rel.begin() == "..") return p;
  return rel.generic_string();
}

std::string table_file_text(const GridConfig& cfg, const GridResult& r) {
  std::ostringstream os;
  hm::write_lpv_table(os, r.table);
  const auto& ex = cfg.excitation;
  char b[512];
  std::snprintf(b, sizeof b, "from six settled holds of %g s (up to %g s until settled) at baseline +- amplitude, kept by the fit",
                ex.hold_s, ex.hold_max_s);
  const std::string gains = ex.hold_s > 0 ? b : "fitted (no holds)";
  os << "# ---- identification report (dieselmpc identify, docs/identify.md) ----\n";
  os << "# plant FMU: " << report_path(cfg.system.plant_fmu.string())
     << "\n# emissions FMU: " << report_path(cfg.system.emissions_fmu.string())
     << "\n# baseline: " << report_path(cfg.baseline.source) << "\n";
  std::snprintf(b, sizeof b,
                "# excitation: random binary, clock %g s, EGR +-%g %%, VGT +-%g %% (open), fuel +-max(%g x w_inj, %g mg); "
                "settle %g s, record %g s, seed %llu; airpath steady-state gains %s\n",
                ex.clock_s, ex.amp_egr_pct, ex.amp_vgt_pct, ex.amp_fuel_frac, ex.amp_fuel_min_mg, ex.settle_s,
                ex.record_s, static_cast<unsigned long long>(ex.seed),
                gains.c_str());
  os << b;
  if (ex.tipin_holds && ex.hold_s > 0) {
    auto move = [](double d, const char* bound, double end) {
      std::ostringstream m;
      if (std::isinf(d)) m << "to " << end << " %";
      else m << "by " << d << " %-points, not " << bound << " " << end << " %";
      return m.str();
    };
    os << "# emissions steady-state gains: EGR and VGT directions from the baseline to two tip-in holds (EGR closed "
       << move(ex.tipin_egr_pct, "below", ex.egr_min) << ", VGT opened " << move(ex.tipin_vgt_pct, "above", ex.vgt_max)
       << "), fuel from its pair (--tipin-holds)\n";
  }
  std::snprintf(b, sizeof b,
                "# flags: ill-conditioned when the scaled regressor condition number > %g; STABILIZED_* when the LS optimum "
                "had a spectral radius above the bound %g%s (value in brackets) and the bounded optimum is used\n",
                cfg.ls.max_condition, cfg.ls.max_spectral_radius,
                cfg.ls.emissions_no_slower_than_airpath ? " (emissions: also the airpath's radius^(Ts_em/Ts_air))" : "");
  os << b;
  if (!r.soot_lambda_note.empty()) os << "# soot lambda term: " << r.soot_lambda_note << "\n";
  os << "# i j N_e_rpm w_inj_mg u_egr_pct u_vgt_pct cond_emissions cond_airpath rank_em rank_ap flags\n";
  for (const auto& p : r.points) {
    std::string flags;
    if (!p.ok) {
      flags = "FAILED";
      if (p.filled_from)
        flags += "(filled_from_" + std::to_string(p.filled_from->first) + "_" + std::to_string(p.filled_from->second) + ")";
    } else {
      if (p.emissions.unstable) flags += "UNSTABLE_EMISSIONS ";
      if (p.airpath.unstable) flags += "UNSTABLE_AIRPATH ";
      char r[64];
      if (p.emissions.stabilized) {
        std::snprintf(r, sizeof r, "STABILIZED_EMISSIONS(%.4f) ", p.emissions.spectral_radius_unconstrained);
        flags += r;
      }
      if (p.airpath.stabilized) {
        std::snprintf(r, sizeof r, "STABILIZED_AIRPATH(%.4f) ", p.airpath.spectral_radius_unconstrained);
        flags += r;
      }
      if (p.emissions.ill_conditioned) flags += "ILL-CONDITIONED_EMISSIONS ";
      if (p.airpath.ill_conditioned) flags += "ILL-CONDITIONED_AIRPATH ";
      if (flags.empty()) flags = "ok";
    }
    std::snprintf(b, sizeof b, "# %d %d %g %g %.6g %.6g %.6g %.6g %d %d %s\n", p.op.i, p.op.j, p.op.N_e_rpm,
                  p.op.w_inj_mg, p.op.u_egr_pct, p.op.u_vgt_pct, p.ok ? p.emissions.condition : NAN,
                  p.ok ? p.airpath.condition : NAN, p.emissions.rank, p.airpath.rank, flags.c_str());
    os << b;
    if (!p.ok) os << "#   error: " << p.error << "\n";
    for (const auto& n : p.plant_notes) os << "#   plant: " << n << "\n";
  }
  return os.str();
}

void write_table_file(const std::string& path, const GridConfig& cfg, const GridResult& r) {
  const std::string text = table_file_text(cfg, r);
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) throw std::runtime_error(tmp + ": cannot open for writing");
    f << text;
    if (!f) throw std::runtime_error(tmp + ": write failed");
  }
  std::filesystem::rename(tmp, path);
}

}  // namespace dieselmpc::identify
