// The report's JSON: every number reads back as the double that was written.
#include <barymap/io/json.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <random>

namespace {

TEST(Json, NumbersRoundTripExactlyAndStayShort) {
  // Values that %.10g lost (a latitude to 1e-10 deg, a tiny sigma) and random doubles of every scale.
  std::vector<double> values = {22.3363238050, 114.26371420917, 0.1234567, 1e-300, -2.5e17, 0.1, 1.0 / 3.0};
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-40, 40);
  for (int k = 0; k < 2000; ++k) values.push_back(std::ldexp(mantissa(rng), exponent(rng)));
  for (double v : values) {
    barymap::io::Json j = barymap::io::Json::array();
    j.push(v);
    const std::string text = j.dump(0);
    ASSERT_GE(text.size(), 3u);
    const double back = std::strtod(text.c_str() + 1, nullptr);
    EXPECT_EQ(back, v) << text;
  }
  // Short where short is exact: what a person typed comes back as typed.
  EXPECT_EQ(barymap::io::roundTripText(0.1), "0.1");
  EXPECT_EQ(barymap::io::roundTripText(0.1234567), "0.1234567");
  EXPECT_EQ(barymap::io::roundTripText(22.336323805), "22.336323805");
}

}  // namespace
