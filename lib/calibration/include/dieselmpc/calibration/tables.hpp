// The calibration tables written by `dieselmpc calibrate` (resources/calibration/) and read by the cycle
// driver, the identification step and the controller FMU:
//   full_load_curve.csv       FullLoadCurve       M_max(N_e), motoring torque, power, full-load fuel
//   torque_fuel_map.csv       TorqueFuelMap       M_e(N_e, w_inj) at the baseline actuator positions, inverse
//   baseline_calibration.csv  BaselineCalibration u_egr, u_vgt, p_im_trg, chi_egr_trg on the (N_e, w_inj) grid
// Files are CSV (lib/csv layout: '#' header lines naming the command, version, grid and
// limits; a name row; a unit row; numeric rows). Look-ups interpolate (bilinearly on grids, linearly on the
// curve) and clamp at the edges, never extrapolate. Every load error is a TableError naming file:line.
// Library: target dmpc_calibration. Everything here is immutable after load and safe to share across threads.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace dieselmpc::calibrate {

class TableError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// Provenance and settings written as '# key: value' lines at the top of every table file.
struct TableHeader {
  std::string title;    // first line, e.g. "full-load torque curve of the DieselAirpath plant"
  std::string command;  // the command line that produced the file
  std::string version;  // dieselmpc version
  std::vector<std::pair<std::string, std::string>> entries;  // further "key: value" lines (limits, grid, ...)
  // Value of a key, or "" when absent.
  std::string get(const std::string& key) const;
};

// A rectangular table v(x, y) on strictly increasing axes; bilinear interpolation, clamped at the edges.
class Grid2D {
public:
  Grid2D() = default;
  Grid2D(std::vector<double> x, std::vector<double> y, std::vector<double> values_x_major);  // values[i*ny+j]
  double operator()(double x, double y) const;
  double at(std::size_t i, std::size_t j) const { return v_[i * y_.size() + j]; }
  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& y() const { return y_; }
  const std::vector<double>& values() const { return v_; }

private:
  std::vector<double> x_, y_, v_;
};

// ---------------------------------------------------------------------------------------------- full load
struct FullLoadPoint {
  double N_e_rpm;
  double M_max_Nm;         // maximum steady-state brake torque within the limits
  double w_inj_mg;         // fuel at that point
  double u_egr_pct, u_vgt_pct;  // actuator positions at that point
  double lambda_O, p_em_kPa, n_t_rpm, p_im_kPa, chi_egr_pct;  // resulting values (for the record)
  double M_motoring_Nm;    // closed-throttle (zero-fuel) brake torque, negative
  unsigned active_limits;  // bit mask of the limits active at the optimum (kLimit* below); 0 = none
};

// Bits of FullLoadPoint::active_limits (the file stores the number).
inline constexpr unsigned kLimitSmoke = 1;  // lambda_O at lambda_min
inline constexpr unsigned kLimitPem = 2;    // p_em at p_em_max
inline constexpr unsigned kLimitTurbo = 4;  // n_t at n_t_max
inline constexpr unsigned kLimitFuel = 8;   // fuel at its maximum
inline constexpr unsigned kLimitStruggled = 16;  // optimiser result from fewer successful starts than asked
// the plant injected less than requested at the optimum (a plant FMU's own smoke limiter or fuel cap): the
// point's fuel is what it injected (w_inj_used)
inline constexpr unsigned kLimitPlant = 32;
// "smoke+p_em", ... ("none" for 0).
std::string limits_to_string(unsigned active_limits);

class FullLoadCurve {
public:
  FullLoadCurve() = default;
  explicit FullLoadCurve(std::vector<FullLoadPoint> points, TableHeader header = {});
  static FullLoadCurve load(const std::filesystem::path& file);
  void save(const std::filesystem::path& file) const;

  // Linear interpolation over speed, clamped to [N_e_min, N_e_max].
  double M_max_Nm(double N_e_rpm) const;
  double motoring_torque_Nm(double N_e_rpm) const;
  double fuel_max_mg(double N_e_rpm) const;
  double power_kW(double N_e_rpm) const;  // M_max(N_e) * 2 pi N_e / 60

  double N_e_min_rpm() const;
  double N_e_max_rpm() const;
  double N_e_Pmax_rpm() const { return n_pmax_; }  // speed of maximum power (on the interpolated curve)
  double P_max_kW() const { return p_max_; }
  double N_e_Mmax_rpm() const { return n_mmax_; }  // speed of maximum torque (a grid speed)
  double M_peak_Nm() const { return m_peak_; }
  // Lowest / highest speed in the range where power_kW(N) >= fraction * P_max (for the cycles' n_lo,
  // n_hi, n_95h). If the power at the range edge is above the fraction, returns that edge.
  double lowest_speed_at_power_rpm(double fraction) const;
  double highest_speed_at_power_rpm(double fraction) const;

  const std::vector<FullLoadPoint>& points() const { return pts_; }
  const TableHeader& header() const { return header_; }

private:
  std::vector<FullLoadPoint> pts_;
  std::vector<double> n_, m_, mot_, w_;  // columns of pts_, for allocation-free look-ups
  TableHeader header_;
  double n_pmax_ = 0, p_max_ = 0, n_mmax_ = 0, m_peak_ = 0;
};

// ------------------------------------------------------------------------------------ torque <-> fuel map
// M_e on a grid of (N_e, w_inj), the plant at steady state with the baseline actuator positions (those of
// BaselineCalibration at the same point). The w_inj axis starts at 0 mg, whose row is the motoring torque.
// Torque rises strictly with fuel on every speed row (checked on load), so the inverse is unique.
class TorqueFuelMap {
public:
  TorqueFuelMap() = default;
  // `fuel_max_mg_at_speed[i]` is the full-load fuel at N_e axis value i (the inverse's upper clamp).
  TorqueFuelMap(Grid2D torque_Nm, std::vector<double> fuel_max_mg_at_speed, TableHeader header = {});
  static TorqueFuelMap load(const std::filesystem::path& file);
  void save(const std::filesystem::path& file) const;

  double torque_Nm(double N_e_rpm, double w_inj_mg) const;  // bilinear, clamped
  // The fuel whose torque_Nm(N_e, .) equals M_e: at N_e the torque is piecewise linear and strictly rising
  // in fuel, so it is inverted exactly; clamped to [0, fuel_max_mg(N_e)]. Monotone in M_e.
  double fuel_for_torque_mg(double N_e_rpm, double M_e_Nm) const;
  double fuel_max_mg(double N_e_rpm) const;  // full-load fuel, linear in speed, clamped

  const Grid2D& grid() const { return torque_; }
  const std::vector<double>& fuel_max_mg_at_speed() const { return fuel_max_; }
  const TableHeader& header() const { return header_; }

private:
  Grid2D torque_;
  std::vector<double> fuel_max_;
  TableHeader header_;
};

// ------------------------------------------------------------------------------------ baseline calibration
struct BaselinePoint {
  double u_egr_pct, u_vgt_pct;        // actuator positions (EGR 0 = closed, VGT 100 = open)
  double p_im_trg_kPa, chi_egr_trg_pct;  // the steady state they give: the controller's targets
  // Resulting values, for the record and the tests.
  double M_e_Nm, lambda_O, p_em_kPa, n_t_rpm, NOx_ppm, soot_mg_m3, bsfc_g_kWh;
  int full_load;  // 1: at or above the full-load fuel at this speed (full-load actuator positions)
};

class BaselineCalibration {
public:
  BaselineCalibration() = default;
  // points[i*n_fuel + j] at (N_e[i], w_inj[j])
  BaselineCalibration(std::vector<double> N_e_rpm, std::vector<double> w_inj_mg, std::vector<BaselinePoint> points,
                      TableHeader header = {});
  static BaselineCalibration load(const std::filesystem::path& file);
  void save(const std::filesystem::path& file) const;

  // Bilinear, clamped to the grid.
  double u_egr_pct(double N_e_rpm, double w_inj_mg) const;
  double u_vgt_pct(double N_e_rpm, double w_inj_mg) const;
  double p_im_trg_kPa(double N_e_rpm, double w_inj_mg) const;
  double chi_egr_trg_pct(double N_e_rpm, double w_inj_mg) const;

  const std::vector<double>& N_e_axis_rpm() const { return n_; }
  const std::vector<double>& w_inj_axis_mg() const { return w_; }
  const BaselinePoint& at(std::size_t i_speed, std::size_t j_fuel) const { return pts_[i_speed * w_.size() + j_fuel]; }
  const std::vector<BaselinePoint>& points() const { return pts_; }
  const TableHeader& header() const { return header_; }
  // The four interpolated tables (e.g. to pack into the controller FMU's resources).
  const Grid2D& u_egr_grid() const { return egr_; }
  const Grid2D& u_vgt_grid() const { return vgt_; }
  const Grid2D& p_im_trg_grid() const { return pim_; }
  const Grid2D& chi_egr_trg_grid() const { return chi_; }

private:
  std::vector<double> n_, w_;
  std::vector<BaselinePoint> pts_;
  TableHeader header_;
  Grid2D egr_, vgt_, pim_, chi_;
};

// Default file names in the output folder.
inline constexpr const char* kFullLoadFile = "full_load_curve.csv";
inline constexpr const char* kTorqueFuelFile = "torque_fuel_map.csv";
inline constexpr const char* kBaselineFile = "baseline_calibration.csv";

}  // namespace dieselmpc::calibrate
