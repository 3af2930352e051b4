#include "dieselmpc/retarget/tunings.hpp"

#include "file_edit.hpp"

#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/hierarchicalmpc/airpath_parameters.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"

namespace dieselmpc::retarget {
namespace fs = std::filesystem;
namespace hm = hierarchicalmpc;

using detail::num;
using detail::read_text;
using detail::replace_once;

std::string AirpathChoice::summary() const {
  const hm::AirpathTuningResult& r = result;
  std::string s = "inner airpath MPC: R_fb and R_fb_output = the controller's defaults x " + num(r.scale, "%g") +
                  " by the rule of docs/hierarchicalmpc.md (\"Choosing the airpath weights for another plant\": contraction "
                  "of the actuator moves <= 0.2 at every grid point under one extra sample of delay and 1.5x gain); worst "
                  "contraction " + num(r.worst_contraction, "%.3g");
  if (r.worst_i >= 0) s += " at grid point (" + std::to_string(r.worst_i) + ", " + std::to_string(r.worst_j) + ")";
  s += ", " + std::to_string(judged_points) + " of " + std::to_string(r.points.size()) + " points judged (the others have an actuator at a limit)";
  if (!r.satisfied) s += "; NOT satisfied at any scale up to 256: the scale that came closest";
  return s + "; the other weights and the rate limits are the defaults";
}

AirpathChoice choose_airpath(const fs::path& lpv_table, const hm::AirpathTuningRule& rule) {
  const hm::LpvTable table = hm::read_lpv_table_file(lpv_table.string());
  hm::AirpathMpcParameters defaults;
  defaults.sample_time_s = table.sample_time_airpath_s;
  AirpathChoice c;
  c.result = hm::choose_airpath_weights(table, defaults, rule);
  for (const auto& p : c.result.points) c.judged_points += p.limited ? 0 : 1;
  c.values = hm::airpath_parameter_values(c.result.parameters);
  return c;
}

std::string tuning_ssv(const fs::path& shipped, double soot_ratio, const std::vector<std::pair<std::string, double>>& airpath,
                       const std::string& rule_comment) {
  std::string s = read_text(shipped);
  const std::string key = "<ssv:Parameter name=\"soot_max\"><ssv:Real value=\"";
  const auto at = s.find(key);
  if (at == std::string::npos) throw std::runtime_error(shipped.string() + ": no soot_max parameter");
  const auto end = s.find('"', at + key.size());
  const double shipped_soot = std::stod(s.substr(at + key.size(), end - at - key.size()));
  s.replace(at + key.size(), end - at - key.size(), num(shipped_soot * soot_ratio, "%.4g"));
  std::string added = "    <ssv:Parameter name=\"lpv_file\"><ssv:String value=\"file:../lpv/lpv_tables.txt\"/></ssv:Parameter>\n"
                      "    <ssv:Parameter name=\"targets_file\"><ssv:String value=\"file:../calibration/baseline_calibration.csv\"/></ssv:Parameter>\n";
  for (const auto& [name, value] : airpath) {
    // %.17g: the value the rule chose, exactly (the defaults written back are the defaults, bit for bit).
    const std::string line = "<ssv:Parameter name=\"" + name + "\"><ssv:Real value=\"" + num(value, "%.17g") + "\"/></ssv:Parameter>";
    const auto old = s.find("<ssv:Parameter name=\"" + name + "\">");
    if (old != std::string::npos) s.replace(old, s.find("</ssv:Parameter>", old) + 16 - old, line);
    else added += "    " + line + "\n";
  }
  replace_once(s, "  </ssv:Parameters>", added + "  </ssv:Parameters>", shipped);
  replace_once(s, "<ssv:ParameterSet", "<!-- " + rule_comment + " -->\n<ssv:ParameterSet", shipped);
  return s;
}

}  // namespace dieselmpc::retarget
