#include "reenact/selftest.hpp"

#include <gtest/gtest.h>

TEST(foundation, selftest_residual_is_zero) { EXPECT_LT(reenact::selftest_residual(), 1e-9); }

TEST(foundation, build_info_names_libraries) {
  const std::string info = reenact::build_info();
  EXPECT_NE(info.find("Eigen 3."), std::string::npos) << info;
  EXPECT_NE(info.find("OpenCV 4."), std::string::npos) << info;
}
