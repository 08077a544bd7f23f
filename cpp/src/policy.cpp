#include "sasc/policy.hpp"

#include <stdexcept>
#include <string>

#include "sasc/validate.hpp"

namespace sasc {

void AffinePolicy::validate(int N) const {
  const auto n = [](auto size) { return std::to_string(size); };
  if (u_ff.size() != N) throw std::invalid_argument("policy u_ff must have " + n(N) + " entries, got " + n(u_ff.size()));
  if (static_cast<int>(K.size()) != N) throw std::invalid_argument("policy K must have " + n(N) + " rows, got " + n(K.size()));
  if (static_cast<int>(x_ref.size()) != N)
    throw std::invalid_argument("policy x_ref must have " + n(N) + " rows, got " + n(x_ref.size()));
  require_finite("policy u_ff", u_ff);
  for (int k = 0; k < N; ++k) {
    require_finite("policy K", K[k]);
    require_finite("policy x_ref", x_ref[k]);
  }
}

}  // namespace sasc
