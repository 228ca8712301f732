find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests mirror the source tree: tests/unit/engine/<stage>/*_test.cpp -> okrobot_unit_<stage>,
# tests/unit/server/*_test.cpp -> okrobot_unit_server. Adding a test file needs no edit here.
set(OKROBOT_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "The shared test data folder (optional)")
file(GLOB stage_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/unit/engine/*)
foreach(dir ${stage_dirs} ${CMAKE_CURRENT_SOURCE_DIR}/unit/server)
  get_filename_component(stage ${dir} NAME)
  file(GLOB test_srcs CONFIGURE_DEPENDS ${dir}/*.cpp)
  if(NOT test_srcs)
    continue()
  endif()
  set(target okrobot_unit_${stage})
  add_executable(${target} ${test_srcs})
  if(stage STREQUAL "server")
    target_link_libraries(${target} PRIVATE okrobot_server GTest::gtest_main GTest::gmock)
  else()
    target_link_libraries(${target} PRIVATE okrobot_${stage} GTest::gtest_main GTest::gmock)
  endif()
  target_compile_definitions(${target} PRIVATE
    OKROBOT_SHARED_DIR="${OKROBOT_SHARED_DIR}" OKROBOT_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    OKROBOT_BINARY="$<TARGET_FILE:okrobot>")
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  if(stage STREQUAL "mapping")
    # The builder's tests map real synthetic scans written by the sim stage.
    target_link_libraries(${target} PRIVATE okrobot_sim)
  endif()
  if(stage STREQUAL "manipulation")
    # Grasps and drop points are checked on frames the sim stage renders, against its ground truth.
    target_link_libraries(${target} PRIVATE okrobot_sim)
  endif()
  if(stage STREQUAL "robot" OR stage STREQUAL "sim_robot")
    # dds_types_test calls Cyclone functions okrobot's lazy loader does not forward (dds_takecdr).
    target_link_libraries(${target} PRIVATE CycloneDDS::ddsc)
  endif()
  if(stage STREQUAL "perception")
    # The labels backend is checked on real synthetic scans: engine/sim writes them, engine/scan reads them.
    target_link_libraries(${target} PRIVATE okrobot_sim okrobot_scan)
  endif()
  if(stage STREQUAL "robot" OR stage STREQUAL "sim" OR stage STREQUAL "sim_robot")
    # These spawn `okrobot sim` or render frames against wall-clock deadlines: run them alone.
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit RUN_SERIAL TRUE)
  else()
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
  endif()
endforeach()

# Integration tests: Python scripts (Debian's /usr/bin/python3) that start the real binary.
file(GLOB integration_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_*.py)
foreach(script ${integration_tests})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME integration.${name} COMMAND /usr/bin/python3 ${script})
  # RUN_SERIAL: they start servers and simulators that load both cores; overlapping them starves
  # the simulator's camera (seen in CI) and measures nothing useful.
  set_tests_properties(integration.${name} PROPERTIES LABELS integration TIMEOUT 600 RUN_SERIAL TRUE
    ENVIRONMENT "OKROBOT_BINARY=$<TARGET_FILE:okrobot>;OKROBOT_SOURCE_DIR=${CMAKE_SOURCE_DIR};OKROBOT_SHARED_DIR=${OKROBOT_SHARED_DIR}")
endforeach()

# The runtime image installs scripts/runtime-packages.txt (and scripts/runtime-packages-torch.txt
# when built with the torch backend) only: the lists must name the package of every library okrobot
# links or dlopen()s (ldd + dpkg's file lists; about a second, no container engine needed).
set(okrobot_runtime_lists --list ${CMAKE_SOURCE_DIR}/scripts/runtime-packages.txt)
if(OKROBOT_WITH_TORCH)
  list(APPEND okrobot_runtime_lists --list ${CMAKE_SOURCE_DIR}/scripts/runtime-packages-torch.txt)
endif()
add_test(NAME packaging.runtime_packages COMMAND /usr/bin/python3
  ${CMAKE_CURRENT_SOURCE_DIR}/packaging/check_runtime_packages.py ${okrobot_runtime_lists}
  --dlopen $<TARGET_SONAME_FILE_NAME:CycloneDDS::ddsc> $<TARGET_FILE:okrobot>)
set_tests_properties(packaging.runtime_packages PROPERTIES LABELS packaging TIMEOUT 60)

# Browser tests (tests/browser): playwright-core from web/node_modules drives Debian's chromium
# against the real server + sim. A test prints "SKIP: <why>" and exits 77 when chromium,
# web/node_modules or web/dist is missing. Screenshots go to <build>/screenshots.
find_program(OKROBOT_NODE node)
# browser.jobs: Maps/Find/Jobs against the real server + `okrobot sim --speed 10` (map, alignment, jobs, cancel).
foreach(name desktop phone jobs)
  if(name STREQUAL "jobs")
    set(args ${CMAKE_CURRENT_SOURCE_DIR}/browser/jobs_test.mjs)
  else()
    set(args ${CMAKE_CURRENT_SOURCE_DIR}/browser/app_test.mjs ${name})
  endif()
  if(OKROBOT_NODE)
    add_test(NAME browser.${name} COMMAND ${OKROBOT_NODE} ${args})
  else()
    add_test(NAME browser.${name} COMMAND ${CMAKE_COMMAND} -E echo "SKIP: node not found (scripts/deps installs it)")
  endif()
  set_tests_properties(browser.${name} PROPERTIES LABELS browser TIMEOUT 600 RUN_SERIAL TRUE SKIP_RETURN_CODE 77
    SKIP_REGULAR_EXPRESSION "^SKIP: "
    ENVIRONMENT "OKROBOT_BINARY=$<TARGET_FILE:okrobot>;OKROBOT_SOURCE_DIR=${CMAKE_SOURCE_DIR};OKROBOT_SCREENSHOTS=${CMAKE_BINARY_DIR}/screenshots")
endforeach()

# Benchmarks (Google Benchmark): one executable per file in tests/bench.
find_package(benchmark REQUIRED)
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
foreach(src ${bench_srcs})
  get_filename_component(name ${src} NAME_WE)
  add_executable(okrobot_bench_${name} ${src})
  target_link_libraries(okrobot_bench_${name} PRIVATE okrobot_server benchmark::benchmark)
  target_compile_definitions(okrobot_bench_${name} PRIVATE OKROBOT_SHARED_DIR="${OKROBOT_SHARED_DIR}")
endforeach()

# Fuzz targets (libFuzzer; configure with clang and -DOKROBOT_FUZZ=ON, see scripts/fuzz).
if(OKROBOT_FUZZ)
  file(GLOB fuzz_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/*.cpp)
  foreach(src ${fuzz_srcs})
    get_filename_component(name ${src} NAME_WE)
    add_executable(okrobot_fuzz_${name} ${src})
    target_compile_options(okrobot_fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_options(okrobot_fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    # The LZFSE target needs only the scan stage; the others drive the server's request path.
    if(name MATCHES "^lzfse")
      target_link_libraries(okrobot_fuzz_${name} PRIVATE okrobot_scan)
    else()
      target_link_libraries(okrobot_fuzz_${name} PRIVATE okrobot_server libzip::zip)
    endif()
  endforeach()
endif()
