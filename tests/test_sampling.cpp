#include <gtest/gtest.h>
#include "core/sampling.h"
TEST(Placeholder, Builds) { SUCCEED(); }
