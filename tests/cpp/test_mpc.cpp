// Tests of test_mpc (filled in by its work item).
#include <gtest/gtest.h>
