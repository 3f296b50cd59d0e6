# wair @VERSION@: the generated C of the HROM and VLIP models of Husky, @EMITTER@ emitter
# (source hash @SOURCE_HASH@), written by `wair export-c`. Rewrite it with a newer wair rather
# than editing it: every file here is generated.
#
#   cmake -S . -B build && cmake --build build && cmake --install build --prefix <prefix>
#
# then, in the robot's build, find_package(wair) (with <prefix> or this build folder on
# CMAKE_PREFIX_PATH) and target_link_libraries(<target> PRIVATE wair::wair).
cmake_minimum_required(VERSION 3.16...3.31)
project(wair VERSION @CMAKE_VERSION@ DESCRIPTION "Generated HROM and VLIP models of Husky (@EMITTER@ emitter)" LANGUAGES C)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Release unless told otherwise, when built on its own (not as a subdirectory of the robot's build).
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type: Debug, Release, RelWithDebInfo or MinSizeRel" FORCE)
endif()

add_library(wair_@EMITTER@
@SOURCES@)
add_library(wair::wair_@EMITTER@ ALIAS wair_@EMITTER@)
add_library(wair::wair ALIAS wair_@EMITTER@)
# Static by default (BUILD_SHARED_LIBS=ON for a shared library), position independent so that it
# links into a shared library or a plugin of the robot's software.
set_target_properties(wair_@EMITTER@ PROPERTIES
  C_STANDARD 99
  C_STANDARD_REQUIRED ON
  C_EXTENSIONS OFF
  POSITION_INDEPENDENT_CODE ON
  WINDOWS_EXPORT_ALL_SYMBOLS ON)
target_include_directories(wair_@EMITTER@
  PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include/wair)
# The numbers of wair's Python runtime, bit for bit: the C evaluates every operation in the order
# written, with no contraction into FMA (ISO C99 without extensions, -ffp-contract=off), and math.h
# need not set errno.
# Generated functions take every model input, used or not: a robot build's -Wextra -Werror (set
# for the whole tree, add_subdirectory included) must not fail on an unused parameter here.
target_compile_options(wair_@EMITTER@ PRIVATE
  "$<$<C_COMPILER_ID:GNU,Clang,AppleClang>:-ffp-contract=off;-fno-math-errno;-Wno-unused-parameter>")
if(UNIX)
  target_link_libraries(wair_@EMITTER@ PRIVATE m)
endif()

set(WAIR_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/wair)
install(CODE "set(WAIR_CMAKE_DIR \"${WAIR_CMAKE_DIR}\")")
install(SCRIPT cmake/wairPrefixCheck.cmake)  # first: a prefix holding another emitter's export is refused
install(TARGETS wair_@EMITTER@ EXPORT wairTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES
@HEADERS@
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/wair)
install(EXPORT wairTargets NAMESPACE wair:: DESTINATION ${WAIR_CMAKE_DIR})

# find_package(wair) from the install prefix and from this build folder.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/wairConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
configure_file(cmake/wairConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/wairConfig.cmake COPYONLY)
export(EXPORT wairTargets NAMESPACE wair:: FILE ${CMAKE_CURRENT_BINARY_DIR}/wairTargets.cmake)
install(FILES cmake/wairConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/wairConfigVersion.cmake
  DESTINATION ${WAIR_CMAKE_DIR})
