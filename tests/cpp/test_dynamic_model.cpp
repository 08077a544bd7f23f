// DynamicModel (dynamic_model.hpp): the cart-pole through std::function against CartPole itself,
// central differences against the analytic Jacobians, the linear factory, and the constructor's
// errors.

#include <gtest/gtest.h>

#include <atomic>
#include <random>

#include "sasc/cartpole.hpp"
#include "sasc/dynamic_model.hpp"
#include "sasc/model.hpp"
#include "sasc/stop.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

static_assert(!DynamicModel::kFixedSize);
static_assert(DynamicModel::kNx == Eigen::Dynamic && DynamicModel::kNu == Eigen::Dynamic &&
              DynamicModel::kNy == Eigen::Dynamic);
static_assert(detail::HasFallen<DynamicModel>::value);
static_assert(!detail::HasStepPair<DynamicModel>::value && !detail::HasCurvature<DynamicModel>::value);

/// CartPole's functions (its control is a double) as a DynamicModel's.
DynamicModel::Functions cartpole_functions(const CartPole& cp, bool analytic) {
  DynamicModel::Functions fns;
  fns.f = [cp](const Vec& x, const Vec& u, Vec& next) { next = cp.step(State(x), u(0)); };
  fns.h = [](const Vec& x, Vec& y) { y = CartPole::output(State(x)); };
  if (analytic) {
    fns.jacobians = [cp](const Vec& x, const Vec& u, Mat& A, Mat& B) {
      State next, b;
      MatXX a;
      cp.step_jacobians(State(x), u(0), next, a, b);
      A = a;
      B = b;
    };
    fns.output_jacobian = [](const Vec&, Mat& C) { C = CartPole::output_jacobian(); };
  }
  fns.fallen = [](const Vec& x, double limit) { return std::abs(x(0)) > limit; };
  return fns;
}

Vec control(double u) { return Vec::Constant(1, u); }

class DynamicCartPole : public ::testing::TestWithParam<Integrator> {
 protected:
  CartPole cp{CartPoleParams{0.6, 0.3, 0.35, 9.81, 0.05, GetParam()}};
};

TEST_P(DynamicCartPole, StepAndOutputAreCartPolesBitForBit) {
  const DynamicModel model(4, 1, 2, cartpole_functions(cp, false), "cartpole");
  std::mt19937_64 gen(1);
  std::uniform_real_distribution<double> force(-20, 20);
  for (int i = 0; i < 200; ++i) {
    const State x = test::random_state(gen);
    const double u = force(gen);
    const Vec next = model.step(x, control(u));
    ASSERT_EQ(next.size(), 4);
    EXPECT_TRUE((next.array() == cp.step(x, u).array()).all()) << "at sample " << i;
    EXPECT_TRUE((model.output(x).array() == CartPole::output(x).array()).all());
  }
}

TEST_P(DynamicCartPole, CentralDifferencesMatchTheAnalyticJacobians) {
  const DynamicModel model(4, 1, 2, cartpole_functions(cp, false), "cartpole");
  EXPECT_FALSE(model.has_jacobians());
  std::mt19937_64 gen(2);
  std::uniform_real_distribution<double> force(-20, 20);
  double worst = 0;
  for (int i = 0; i < 200; ++i) {
    const State x = test::random_state(gen);
    const double u = force(gen);
    Vec next;
    Mat A, B;
    model.step_jacobians(x, control(u), next, A, B);
    State next_ref, B_ref;
    MatXX A_ref;
    cp.step_jacobians(x, u, next_ref, A_ref, B_ref);
    ASSERT_EQ(A.rows(), 4);
    ASSERT_EQ(A.cols(), 4);
    ASSERT_EQ(B.rows(), 4);
    ASSERT_EQ(B.cols(), 1);
    EXPECT_TRUE((next.array() == next_ref.array()).all());
    worst = std::max({worst, test::rel_err(A, Mat(A_ref)), test::rel_err(B, Mat(B_ref))});
    EXPECT_LT(test::rel_err(model.output_jacobian(x), Mat(CartPole::output_jacobian())), 1e-12);
  }
  EXPECT_LT(worst, 1e-7);
}

TEST_P(DynamicCartPole, GivenJacobiansArePassedThrough) {
  const DynamicModel model(4, 1, 2, cartpole_functions(cp, true), "cartpole");
  EXPECT_TRUE(model.has_jacobians() && model.has_output_jacobian());
  std::mt19937_64 gen(3);
  const State x = test::random_state(gen);
  Vec next;
  Mat A, B;
  model.step_jacobians(x, control(1.5), next, A, B);
  State next_ref, B_ref;
  MatXX A_ref;
  cp.step_jacobians(x, 1.5, next_ref, A_ref, B_ref);
  EXPECT_TRUE((A.array() == Mat(A_ref).array()).all());
  EXPECT_TRUE((B.array() == Mat(B_ref).array()).all());
  EXPECT_TRUE((next.array() == next_ref.array()).all());
  EXPECT_TRUE((model.output_jacobian(x).array() == Mat(CartPole::output_jacobian()).array()).all());
}

INSTANTIATE_TEST_SUITE_P(Integrators, DynamicCartPole, ::testing::Values(Integrator::kEuler, Integrator::kRk4),
                         [](const auto& info) { return std::string(integrator_name(info.param)); });

TEST(DynamicModel, TheConceptsFallbacksWork) {
  const CartPole cp{CartPoleParams{}};
  const DynamicModel model(4, 1, 2, cartpole_functions(cp, false), "cartpole");
  const Vec xa = State(0.1, -0.2, 0.3, 0.4), xb = State(-1.0, 2.0, 0.0, 0.5), u = control(2.0);
  Vec fa, fb;
  model_step_pair(model, xa, xb, u, fa, fb);
  EXPECT_TRUE((fa.array() == model.step(xa, u).array()).all());
  EXPECT_TRUE((fb.array() == model.step(xb, u).array()).all());
  Mat A, B;
  model_step_pair_jacobians(model, xa, xb, u, fa, fb, A, B);
  EXPECT_TRUE((fb.array() == model.step(xb, u).array()).all());
  EXPECT_TRUE(model_fallen(model, State(1.0, 0, 0, 0), 0.5));
  EXPECT_FALSE(model_fallen(model, State(0.2, 0, 0, 0), 0.5));
  EXPECT_FALSE(model_has_curvature(model));
  // Without a predicate the model never falls.
  DynamicModel::Functions fns = cartpole_functions(cp, false);
  fns.fallen = nullptr;
  EXPECT_FALSE(DynamicModel(4, 1, 2, fns).fallen(State(3.0, 0, 0, 0), 0.5));
}

TEST(DynamicModel, StepJacobiansMayOverwriteItsInput) {
  const CartPole cp{CartPoleParams{}};
  const DynamicModel model(4, 1, 2, cartpole_functions(cp, false), "cartpole");
  Vec x = State(0.3, 0.1, -0.2, 0.0);
  const Vec expected = model.step(x, control(1.0));
  Mat A, B, A_ref, B_ref;
  Vec next;
  model.step_jacobians(x, control(1.0), next, A_ref, B_ref);
  model.step_jacobians(x, control(1.0), x, A, B);
  EXPECT_TRUE((x.array() == expected.array()).all());
  EXPECT_TRUE((A.array() == A_ref.array()).all());
}

TEST(DynamicModel, NumericJacobiansWorkForAFixedSizeModel) {
  const CartPole cp{CartPoleParams{}};
  using Control1 = Eigen::Matrix<double, 1, 1>;
  const State x(0.4, -1.0, 0.2, 0.7);
  const Control1 u = Control1::Constant(3.0);
  MatXX A;
  State B;
  numeric_jacobians([&](const State& xs, const Control1& us) { return cp.step(xs, us(0)); }, x, u, A, B);
  State next, B_ref;
  MatXX A_ref;
  cp.step_jacobians(x, 3.0, next, A_ref, B_ref);
  EXPECT_LT(test::rel_err(A, A_ref), 1e-7);
  EXPECT_LT(test::rel_err(B, B_ref), 1e-7);
  MatYX C;
  numeric_output_jacobian([](const State& xs) { return Output(CartPole::output(xs)); }, x, C);
  EXPECT_LT(test::rel_err(C, CartPole::output_jacobian()), 1e-12);
}

TEST(DynamicModel, LinearFactoryOfAnySize) {
  Mat A(4, 4), B(4, 2), C(3, 4);
  A << 1.0, 0.1, 0.0, 0.0,  //
      0.0, 1.0, 0.2, 0.0,   //
      0.0, 0.0, 0.9, 0.3,   //
      -0.1, 0.0, 0.0, 1.1;
  B << 0.0, 1.0,  //
      0.5, 0.0,   //
      0.0, -2.0,  //
      1.0, 1.0;
  C << 1.0, 0.0, 0.0, 0.0,  //
      0.0, 0.0, 1.0, 0.0,   //
      0.5, 0.5, 0.0, -1.0;
  const DynamicModel model = DynamicModel::linear(A, B, C, "lin");
  EXPECT_EQ(model.nx(), 4);
  EXPECT_EQ(model.nu(), 2);
  EXPECT_EQ(model.ny(), 3);
  EXPECT_EQ(model.name(), "lin");
  EXPECT_TRUE(model.linear_output());
  EXPECT_TRUE(model.has_equilibrium());
  EXPECT_TRUE(model.x_eq().isZero(0) && model.x_eq().size() == 4);
  EXPECT_TRUE(model.u_eq().isZero(0) && model.u_eq().size() == 2);
  const Vec x = (Vec(4) << 0.3, -1.0, 2.0, 0.5).finished(), u = (Vec(2) << 1.5, -0.25).finished();
  const Vec ref = A * x + B * u;
  EXPECT_TRUE((model.step(x, u).array() == ref.array()).all());
  const Vec y = C * x;
  EXPECT_TRUE((model.output(x).array() == y.array()).all());
  Vec next;
  Mat Ad, Bd;
  model.step_jacobians(x, u, next, Ad, Bd);
  EXPECT_TRUE((Ad.array() == A.array()).all() && (Bd.array() == B.array()).all());
  EXPECT_TRUE((model.output_jacobian(x).array() == C.array()).all());
  // A copy shares the matrices and gives the same results.
  const DynamicModel copy = model;
  EXPECT_TRUE((copy.step(x, u).array() == ref.array()).all());
  // The built-in model without linear_output is a function model.
  EXPECT_FALSE(DynamicModel(4, 1, 2, cartpole_functions(CartPole{CartPoleParams{}}, false)).linear_output());
}

TEST(DynamicModel, LinearFactoryErrorsNameTheMatrix) {
  const Mat A = Mat::Identity(3, 3), B = Mat::Ones(3, 1), C = Mat::Ones(2, 3);
  EXPECT_EQ(test::message_of([&] { DynamicModel::linear(Mat::Ones(3, 2), B, C); }),
            "A must be square (nx, nx), got (3, 2)");
  EXPECT_EQ(test::message_of([&] { DynamicModel::linear(A, Mat::Ones(2, 1), C); }),
            "B must have nx = 3 rows (A is (3, 3)), got (2, 1)");
  EXPECT_EQ(test::message_of([&] { DynamicModel::linear(A, B, Mat::Ones(2, 4)); }),
            "C must have nx = 3 columns (A is (3, 3)), got (2, 4)");
  EXPECT_EQ(test::message_of([&] { DynamicModel::linear(A, Mat(3, 0), C); }), "B: nu (its columns) must be >= 1, got 0");
  Mat bad = A;
  bad(1, 2) = std::nan("");
  EXPECT_EQ(test::message_of([&] { DynamicModel::linear(bad, B, C); }), "A must be finite, got nan at index (1, 2)");
  EXPECT_EQ(test::message_of([&] { DynamicModel::linear(A, B, C, ""); }), "name must not be empty");
}

TEST(DynamicModel, ConstructorErrorsNameTheParameter) {
  const DynamicModel::Functions fns = cartpole_functions(CartPole{CartPoleParams{}}, false);
  EXPECT_EQ(test::message_of([&] { DynamicModel(0, 1, 2, fns); }), "nx must be >= 1, got 0");
  EXPECT_EQ(test::message_of([&] { DynamicModel(4, -1, 2, fns); }), "nu must be >= 1, got -1");
  EXPECT_EQ(test::message_of([&] { DynamicModel(4, 1, 1001, fns); }), "ny must be <= 1000, got 1001");
  DynamicModel::Functions no_f = fns;
  no_f.f = nullptr;
  EXPECT_EQ(test::message_of([&] { DynamicModel(4, 1, 2, no_f); }),
            "f must be given (the step function f(x, u) -> x_next)");
  DynamicModel::Functions no_h = fns;
  no_h.h = nullptr;
  EXPECT_EQ(test::message_of([&] { DynamicModel(4, 1, 2, no_h); }), "h must be given (the output function h(x) -> y)");
  EXPECT_EQ(test::message_of([&] { DynamicModel(4, 1, 2, fns, ""); }), "name must not be empty");
  using Eq = std::pair<Vec, Vec>;
  EXPECT_EQ(test::message_of([&] { DynamicModel(4, 1, 2, fns, "cp", Eq{Vec::Zero(3), Vec::Zero(1)}); }),
            "equilibrium: x_eq must have nx = 4 entries, got 3");
  EXPECT_EQ(test::message_of([&] { DynamicModel(4, 1, 2, fns, "cp", Eq{Vec::Zero(4), Vec::Zero(2)}); }),
            "equilibrium: u_eq must have nu = 1 entries, got 2");
  EXPECT_EQ(test::message_of([&] { DynamicModel(4, 1, 2, fns, "cp", Eq{Vec::Constant(4, INFINITY), Vec::Zero(1)}); }),
            "equilibrium: x_eq must be finite, got inf at index (0, 0)");
  const std::string gap_message = test::message_of([&] { DynamicModel(4, 1, 2, fns, "cp", Eq{Vec::Zero(4), control(1.0)}); });
  EXPECT_EQ(gap_message.rfind("equilibrium: (x_eq, u_eq) is not an equilibrium: |f(x_eq, u_eq) - x_eq|_inf = ", 0), 0u)
      << gap_message;
  // Upright and at rest with no force: an equilibrium, checked.
  const DynamicModel model(4, 1, 2, fns, "cp", Eq{Vec::Zero(4), Vec::Zero(1)});
  EXPECT_TRUE(model.has_equilibrium());
  EXPECT_FALSE(DynamicModel(4, 1, 2, fns).has_equilibrium());
  EXPECT_TRUE(DynamicModel(4, 1, 2, fns).x_eq().isZero(0));
}

TEST(DynamicModel, WrongSizesAreErrorsNamingTheFunctionOrArgument) {
  const CartPole cp{CartPoleParams{}};
  DynamicModel::Functions fns = cartpole_functions(cp, false);
  fns.f = [](const Vec& x, const Vec&, Vec& next) { next = x.head(3); };
  fns.h = [](const Vec& x, Vec& y) { y = x; };
  fns.output_jacobian = [](const Vec&, Mat& C) { C = Mat::Zero(4, 4); };
  const DynamicModel model(4, 1, 2, fns, "bad");
  const Vec x = Vec::Zero(4), u = Vec::Zero(1);
  try {
    model.step(x, u);
    FAIL() << "no exception";
  } catch (const ModelError& e) {
    EXPECT_STREQ(e.what(), "f(x, u) must give x_next of size (4, 1), got (3, 1)");
  }
  EXPECT_EQ(test::message_of([&] { model.output(x); }), "h(x) must give y of size (2, 1), got (4, 1)");
  EXPECT_EQ(test::message_of([&] { model.output_jacobian(x); }), "output_jacobian(x) must give C of size (2, 4), got (4, 4)");
  Vec next;
  Mat A, B;
  // Through the central differences too.
  EXPECT_EQ(test::message_of([&] { model.step_jacobians(x, u, next, A, B); }),
            "f(x, u) must give x_next of size (4, 1), got (3, 1)");
  EXPECT_EQ(test::message_of([&] { model.step(Vec::Zero(3), u); }), "bad: x must have nx = 4 entries, got 3");
  EXPECT_EQ(test::message_of([&] { model.step(x, Vec::Zero(2)); }), "bad: u must have nu = 1 entries, got 2");
}

TEST(DynamicModel, ExceptionsOfTheFunctionsPropagate) {
  DynamicModel::Functions fns = cartpole_functions(CartPole{CartPoleParams{}}, false);
  fns.f = [](const Vec&, const Vec&, Vec&) { throw std::runtime_error("user's f failed"); };
  const DynamicModel model(4, 1, 2, fns);
  Vec next;
  Mat A, B;
  EXPECT_THROW(model.step(Vec::Zero(4), Vec::Zero(1)), std::runtime_error);
  EXPECT_THROW(model.step_jacobians(Vec::Zero(4), Vec::Zero(1), next, A, B), std::runtime_error);
  EXPECT_THROW(DynamicModel(4, 1, 2, fns, "cp", std::pair<Vec, Vec>{Vec::Zero(4), Vec::Zero(1)}), std::runtime_error);
}

/// A run's stop flag (stop.hpp): the model's functions are not called once it is set, in the
/// thread of the scope only; outside it, or with the flag clear, they are.
TEST(DynamicModel, TheFunctionsAreNotCalledOnceTheThreadsRunStopped) {
  int calls = 0;
  DynamicModel::Functions fns;
  fns.f = [&calls](const Vec& x, const Vec&, Vec& next) { ++calls; next = x; };
  fns.h = [&calls](const Vec& x, Vec& y) { ++calls; y = x.head(1); };
  const DynamicModel model(2, 1, 1, std::move(fns), "counted");
  const Vec x = Vec::Ones(2), u = Vec::Zero(1);
  std::atomic<bool> stop{false};
  {
    const RunStopScope scope(&stop);
    model.step(x, u);
    model.output(x);
    EXPECT_EQ(calls, 2);
    stop.store(true);
    EXPECT_THROW(model.step(x, u), RunStopped);
    EXPECT_THROW(model.output(x), RunStopped);
    Vec next;
    Mat A, B;
    EXPECT_THROW(model.step_jacobians(x, u, next, A, B), RunStopped);  // central differences of f
    EXPECT_EQ(calls, 2);
  }
  model.step(x, u);  // no scope: no run to stop
  EXPECT_EQ(calls, 3);
}

}  // namespace
}  // namespace sasc
