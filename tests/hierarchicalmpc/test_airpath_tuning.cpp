// The rule that chooses the airpath MPC's feedback weights (airpath_tuning.hpp): on a synthetic table, a
// plant with more unmodelled delay than the default weights tolerate makes the linearised closed loop
// oscillate without decaying (the limit cycle's small-signal cause); the rule raises the feedback move weights
// until it contracts, and a run with the chosen weights contracts at every point.
#include <gtest/gtest.h>

#include "dieselmpc/hierarchicalmpc/airpath_parameters.hpp"
#include "dieselmpc/hierarchicalmpc/airpath_tuning.hpp"
#include "dieselmpc/hierarchicalmpc/reference/synthetic_lpv.hpp"

namespace dieselmpc::hierarchicalmpc {
namespace {

TEST(AirpathTuning, ModelEqualToThePlantContractsWithTheDefaults) {
  const LpvTable t = reference::synthetic_table();
  AirpathTuningRule exact;
  exact.delay_samples = 0;
  exact.gain_factor = 1.0;
  const AirpathTuningPoint p = airpath_contraction(t, 0, 0, AirpathMpcParameters{}, exact);
  EXPECT_FALSE(p.limited);
  EXPECT_LT(p.contraction, 0.01);
  const AirpathTuningResult r = choose_airpath_weights(t, AirpathMpcParameters{}, exact);
  EXPECT_TRUE(r.satisfied);
  EXPECT_EQ(r.scale, 1.0);
}

TEST(AirpathTuning, MoreDelayThanTheDefaultsTolerateRaisesTheFeedbackMoveWeights) {
  const LpvTable t = reference::synthetic_table();
  AirpathTuningRule slow_plant;
  slow_plant.delay_samples = 6;  // 0.3 s of unmodelled delay, twice the model's gain
  slow_plant.gain_factor = 2.0;
  const AirpathMpcParameters defaults;
  double worst_default = 0;
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j)
      worst_default = std::max(worst_default, airpath_contraction(t, i, j, defaults, slow_plant).contraction);
  ASSERT_GT(worst_default, slow_plant.max_contraction) << "the case does not exercise the rule";
  const AirpathTuningResult r = choose_airpath_weights(t, defaults, slow_plant);
  ASSERT_TRUE(r.satisfied) << r.worst_contraction;
  EXPECT_GT(r.scale, 1.0);
  EXPECT_LE(r.worst_contraction, slow_plant.max_contraction);
  // Only the feedback move weights changed, by the scale; the rest (FF weights, rate limits) is kept.
  EXPECT_EQ(r.parameters.R_fb, defaults.R_fb * r.scale);
  EXPECT_EQ(r.parameters.R_fb_output, defaults.R_fb_output * r.scale);
  EXPECT_EQ(r.parameters.Q_fb, defaults.Q_fb);
  EXPECT_EQ(r.parameters.R_ff, defaults.R_ff);
  EXPECT_EQ(r.parameters.limits.egr_rate_pct_per_s, defaults.limits.egr_rate_pct_per_s);
  // The smallest such scale: half of it misses the bound somewhere (with half = 1, the defaults above).
  double worst_half = worst_default;
  if (r.scale > 2) {
    AirpathMpcParameters half = defaults;
    half.R_fb *= r.scale / 2;
    half.R_fb_output *= r.scale / 2;
    worst_half = 0;
    for (int i = 0; i < t.num_speeds(); ++i)
      for (int j = 0; j < t.num_fuels(); ++j) {
        const AirpathTuningPoint p = airpath_contraction(t, i, j, half, slow_plant);
        if (!p.limited) worst_half = std::max(worst_half, p.contraction);
      }
  }
  EXPECT_GT(worst_half, slow_plant.max_contraction);
  // The values a tuning file gets, by the FMU's parameter names.
  bool found = false;
  for (const auto& [name, value] : airpath_parameter_values(r.parameters))
    if (name == "R_fb_u_egr") {
      found = true;
      EXPECT_EQ(value, defaults.R_fb[0] * r.scale);
    }
  EXPECT_TRUE(found);
}

TEST(AirpathTuning, BadRuleSettingsAreRefused) {
  const LpvTable t = reference::synthetic_table();
  AirpathTuningRule r;
  r.delay_samples = -1;
  EXPECT_THROW(choose_airpath_weights(t, AirpathMpcParameters{}, r), ParameterError);
  r = {};
  r.max_contraction = 0;
  EXPECT_THROW(choose_airpath_weights(t, AirpathMpcParameters{}, r), ParameterError);
  AirpathMpcParameters bad;
  bad.R_fb[0] = 0;
  EXPECT_THROW(choose_airpath_weights(t, bad, AirpathTuningRule{}), ParameterError);
}

}  // namespace
}  // namespace dieselmpc::hierarchicalmpc
