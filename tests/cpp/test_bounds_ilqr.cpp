// Tests of test_bounds_ilqr (filled in by its work item).
#include <gtest/gtest.h>
