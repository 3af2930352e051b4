#pragma once
// Counts heap allocations made by the current thread (the test binary replaces operator new).
#include <cstddef>

namespace dieselmpc::hierarchicalmpc::test {
std::size_t allocation_count();
}
