#include "sasc/memory.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>

namespace sasc {

namespace {

/// The first number in `path`, or NaN when the file is missing or holds no number ("max").
double read_number(const char* path) {
  std::ifstream in(path);
  double v = 0;
  if (in >> v) return v;
  return std::numeric_limits<double>::quiet_NaN();
}

/// The address space this process uses (/proc/self/statm's first field, in pages), or 0.
double address_space_in_use() {
  const double pages = read_number("/proc/self/statm");
  return std::isfinite(pages) ? pages * double(sysconf(_SC_PAGESIZE)) : 0.0;
}

}  // namespace

double available_memory_bytes() {
  double avail = std::numeric_limits<double>::infinity();
  std::ifstream meminfo("/proc/meminfo");
  std::string key;
  double kb = 0;
  while (meminfo >> key >> kb) {
    if (key == "MemAvailable:") {
      avail = kb * 1024.0;
      break;
    }
    meminfo.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
  }
  rlimit lim{};
  if (getrlimit(RLIMIT_AS, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY)
    avail = std::min(avail, std::max(0.0, double(lim.rlim_cur) - address_space_in_use()));
  const double cgroup_max = read_number("/sys/fs/cgroup/memory.max");  // cgroup v2; "max" reads as NaN
  if (std::isfinite(cgroup_max)) {
    const double current = read_number("/sys/fs/cgroup/memory.current");
    avail = std::min(avail, std::max(0.0, cgroup_max - (std::isfinite(current) ? current : 0.0)));
  }
  return avail;
}

std::string megabytes(double bytes) { return std::to_string(static_cast<long long>(std::ceil(bytes / 1e6))) + " MB"; }

void require_memory(const std::string& params, const std::string& what, double bytes, const std::string& advice) {
  const double avail = available_memory_bytes();
  if (!(bytes > avail)) return;
  throw std::invalid_argument(params + ": " + what + " needs about " + megabytes(bytes) + ", more than the " +
                              megabytes(avail) + " available" + (advice.empty() ? std::string() : "; " + advice));
}

}  // namespace sasc
