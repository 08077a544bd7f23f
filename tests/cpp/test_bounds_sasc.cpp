// Tests of test_bounds_sasc (filled in by its work item).
#include <gtest/gtest.h>
