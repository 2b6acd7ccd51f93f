# Cross-compiling for 64-bit ARM Linux with Debian's aarch64-linux-gnu toolchain and the arm64
# libraries of Debian multiarch (scripts/arm64-check.sh installs both).
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64 -L /usr/aarch64-linux-gnu)
# Headers and arch-independent CMake packages from /usr; libraries from its aarch64 folders.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
