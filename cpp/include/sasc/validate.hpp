#pragma once
/// \file validate.hpp
/// Checks at the core's boundary. Each throws std::invalid_argument naming the parameter, which
/// pybind11 turns into ValueError.

#include <Eigen/Core>
#include <cstddef>
#include <stdexcept>
#include <string>

namespace sasc {

/// Largest horizon N accepted. The SASC solver holds about 1 kB per time step, so the cap is about
/// 1 GB; a larger N is refused before anything is allocated.
inline constexpr long long kMaxHorizon = 1000000;
/// Largest iteration cap accepted (the per-iteration history is reserved up front, 64 bytes each).
inline constexpr long long kMaxIterations = 1000000;

/// `v` with 17 significant digits (every double reads back exactly), for messages.
std::string format_exact(double v);

/// Throws unless lo <= value <= hi ("N must be >= 1, got 0").
void require_in_range(const std::string& name, long long value, long long lo, long long hi);
/// The refusal of require_in_range for a value that does not fit in a long long, shown as `shown`
/// (a Python int): "N must be <= hi, got shown" when `above`, else "N must be >= lo, got shown".
[[noreturn]] void fail_range(const std::string& name, const std::string& shown, bool above, long long lo,
                             long long hi);

/// The accepted range of an integer setting, as data: validate() checks a field with it, and the
/// Python bindings check with it a value too wide for the field's type before narrowing it, so that
/// both refuse it with the same message.
struct IntRange {
  const char* name;
  long long lo, hi;
  /// require_in_range(name, value, lo, hi).
  void require(long long value) const;
};

/// The message of every refused choice, in both layers: "what must be one of 'a', 'b', got shown".
std::string choice_error(const std::string& what, const char* const* names, std::size_t n, const std::string& shown);
/// The index of `name` among the n `names`; throws std::invalid_argument (choice_error) otherwise.
std::size_t choice_index(const std::string& what, const char* const* names, std::size_t n, const std::string& name);

/// The enumerator named `name`, the names given in enumerator order.
template <class Enum, std::size_t n>
Enum parse_choice(const std::string& what, const char* const (&names)[n], const std::string& name) {
  return static_cast<Enum>(choice_index(what, names, n, name));
}
/// The name of `value`, or nullptr when it is not one of the n enumerators.
template <class Enum, std::size_t n>
const char* choice_name(const char* const (&names)[n], Enum value) noexcept {
  const auto i = static_cast<long long>(value);
  return i >= 0 && i < static_cast<long long>(n) ? names[i] : nullptr;
}
/// Throws std::invalid_argument naming `what` unless `value` is one of the n enumerators
/// ("variant must be one of 'stabilized', 'open_loop', got the value 5").
template <class Enum, std::size_t n>
void require_enum(const std::string& what, const char* const (&names)[n], Enum value) {
  if (!choice_name(names, value))
    throw std::invalid_argument(
        choice_error(what, names, n, "the value " + std::to_string(static_cast<long long>(value))));
}
/// Throws unless 1 <= N <= kMaxHorizon.
void require_horizon(const std::string& name, long long N);
/// Throws unless 1 <= n <= kMaxIterations.
void require_iterations(const std::string& name, long long n);
/// Throws unless `value` is finite and > 0.
void require_positive(const std::string& name, double value);
/// Throws unless `value` is finite and >= 0.
void require_nonnegative(const std::string& name, double value);
/// Throws unless `value` is finite.
void require_finite(const std::string& name, double value);
/// Throws unless every entry of `a` is finite.
void require_finite(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a);
/// Throws unless every entry of `a` is finite with magnitude <= limit.
void require_bounded(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, double limit);
/// Throws unless `a` has the given shape ("wrong shape: expected (r, c), got (r', c')").
void require_shape(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Index rows,
                   Eigen::Index cols);
/// Throws unless `a` is square of size n, finite, symmetric (relative 1e-10) and positive
/// semi-definite, or positive definite when `definite` is true.
void require_covariance(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Index n,
                        bool definite);

}  // namespace sasc
