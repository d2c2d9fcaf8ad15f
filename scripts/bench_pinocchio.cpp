// Times Pinocchio's C++ algorithms on assets/edan.urdf's arm (wheels and casters locked),
// the same calls and the same configuration as crates/edan-model/benches/model.rs.
// Built and run by scripts/bench_pinocchio.sh; prints "name median_ns" lines.
#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

using namespace pinocchio;

template <class F> double median_ns(F f) {
  std::vector<double> batches;
  const int n = 20000;
  for (int i = 0; i < 1000; ++i) f();  // warm-up
  for (int b = 0; b < 25; ++b) {
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) f();
    auto t1 = std::chrono::steady_clock::now();
    batches.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
  }
  std::sort(batches.begin(), batches.end());
  return batches[batches.size() / 2];
}

int main(int argc, char** argv) {
  Model full;
  pinocchio::urdf::buildModel(argv[1], full);
  std::vector<JointIndex> locked;
  for (auto n : {"wheel_right_joint", "wheel_left_joint", "caster_right_swivel_joint",
                 "caster_right_wheel_joint", "caster_left_swivel_joint", "caster_left_wheel_joint"})
    locked.push_back(full.getJointId(n));
  Model model = buildReducedModel(full, locked, neutral(full));
  model.gravity.linear() << 0, 0, -9.80665;
  Data data(model);
  Eigen::VectorXd q(8), v(8), a(8);
  q << 0.3, -0.5, 0.7, 1.1, -0.4, 0.9, -0.2, 0.6;
  v << 0.2, -0.1, 0.4, 0.3, -0.5, 0.1, 0.6, -0.3;
  a << 1.0, -0.5, 0.3, 0.2, -0.4, 0.8, -0.6, 0.1;
  const FrameIndex ee = model.getFrameId("tcp"), elbow = model.getFrameId("elbow");
  Data::Matrix6x J1 = Data::Matrix6x::Zero(6, 8), J2 = Data::Matrix6x::Zero(6, 8);
  volatile double sink = 0;
  auto fk = [&] { forwardKinematics(model, data, q); sink = data.oMi[8].translation()[0]; };
  auto jac = [&] {
    computeJointJacobians(model, data, q);
    updateFramePlacement(model, data, ee);
    updateFramePlacement(model, data, elbow);
    getFrameJacobian(model, data, ee, LOCAL_WORLD_ALIGNED, J1);
    getFrameJacobian(model, data, elbow, LOCAL_WORLD_ALIGNED, J2);
    sink = J1(0, 0) + J2(0, 0);
  };
  auto m = [&] { crba(model, data, q); sink = data.M(0, 0); };
  auto g = [&] { computeGeneralizedGravity(model, data, q); sink = data.g[0]; };
  auto c = [&] { computeCoriolisMatrix(model, data, q, v); sink = data.C(0, 0); };
  auto r = [&] { rnea(model, data, q, v, a); sink = data.tau[0]; };
  auto nle = [&] { nonLinearEffects(model, data, q, v); sink = data.nle[0]; };
  auto dj = [&] {
    getFrameJacobianTimeVariation(model, data, ee, LOCAL_WORLD_ALIGNED, J1);
    sink = J1(0, 0);
  };
  auto tick = [&] { jac(); m(); c(); g(); };
  std::printf("fk %.1f\n", median_ns(fk));
  std::printf("two_frame_jacobians %.1f\n", median_ns(jac));
  std::printf("crba %.1f\n", median_ns(m));
  std::printf("gravity %.1f\n", median_ns(g));
  std::printf("coriolis_matrix %.1f\n", median_ns(c));
  std::printf("rnea %.1f\n", median_ns(r));
  std::printf("nonlinear_effects %.1f\n", median_ns(nle));
  computeJointJacobiansTimeVariation(model, data, q, v);
  std::printf("frame_jacobian_time_variation %.1f\n", median_ns(dj));
  std::printf("tick_update %.1f\n", median_ns(tick));
  return 0;
}
