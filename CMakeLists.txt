cmake_minimum_required(VERSION 3.25)
project(okrobot VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(OKROBOT_TESTS "Build tests and benchmarks" ON)
option(OKROBOT_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(OKROBOT_SANITIZE "Build with ASan+UBSan" OFF)

add_compile_options(-Wall -Wextra)
if(OKROBOT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(OKROBOT_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS system program_options)
find_package(nlohmann_json REQUIRED)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(libzip REQUIRED)
find_package(libjpeg-turbo REQUIRED)
# Images: PNG through libpng, EXR through OpenEXR, JPEG through libjpeg-turbo, behind
# engine/scan/image_codec.h. (OpenCV was linked for this before; its imgcodecs pulled in GDAL and
# ~100 more shared libraries, and even its core took ~15 ms of every start-up.)
find_package(PNG REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(urdfdom REQUIRED)
find_package(CycloneDDS REQUIRED)
# Cyclone's headers only: libddsc is dlopen()ed on first use (engine/robot/ddsc_loader.cpp), so
# commands that never touch DDS do not pay for loading it and its dependencies at start-up.
add_library(okrobot_ddsc_headers INTERFACE)
target_include_directories(okrobot_ddsc_headers INTERFACE
  $<TARGET_PROPERTY:CycloneDDS::ddsc,INTERFACE_INCLUDE_DIRECTORIES>)
target_link_libraries(okrobot_ddsc_headers INTERFACE ${CMAKE_DL_LIBS})

# Each engine stage is one static library made of the .cpp files in its folder, so adding a file
# needs no edit here. Dependencies between stages are declared below, nowhere else.
function(okrobot_stage name)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/engine/${name}/*.cpp)
  if(NOT srcs)  # a stage not written yet still links
    set(srcs ${CMAKE_BINARY_DIR}/empty_${name}.cpp)
    file(WRITE ${srcs} "// stage ${name} has no sources yet\n")
  endif()
  add_library(okrobot_${name} STATIC ${srcs})
  target_include_directories(okrobot_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  add_library(okrobot::${name} ALIAS okrobot_${name})
endfunction()

okrobot_stage(core)
target_link_libraries(okrobot_core PUBLIC Threads::Threads nlohmann_json::nlohmann_json spdlog::spdlog
  Eigen3::Eigen PRIVATE yaml-cpp)

okrobot_stage(store)
target_link_libraries(okrobot_store PUBLIC okrobot_core PRIVATE SQLite::SQLite3)

okrobot_stage(scan)
target_link_libraries(okrobot_scan PUBLIC okrobot_core Eigen3::Eigen
  PRIVATE libzip::zip libjpeg-turbo::turbojpeg PNG::PNG OpenEXR::OpenEXR)

# The synthetic world: scenes, renderer, sensor model, trajectories, synth, tasks, ground truth.
# No DDS and no robot library, so mapping and planning tests link it cheaply.
okrobot_stage(sim)
target_link_libraries(okrobot_sim PUBLIC okrobot_core okrobot_scan Eigen3::Eigen
  PRIVATE libzip::zip libjpeg-turbo::turbojpeg)

# Perception: Detector / TextEncoder interfaces and their backends by name (labels, torch, none).
# LibTorch (Debian libtorch-dev) is private: its headers are included by torch_backend.cpp only,
# so no other stage (nor the perception headers) sees them.
# clang 14 cannot compile LibTorch 1.13's headers as C++20 (incomplete c10::IValue in std::vector),
# so the clang fuzz build leaves the torch backend out: it then answers invalid_config.
if(OKROBOT_FUZZ)
  set(okrobot_torch_default OFF)
else()
  set(okrobot_torch_default ON)
endif()
option(OKROBOT_WITH_TORCH "Build the torch perception backend (LibTorch)" ${okrobot_torch_default})
okrobot_stage(perception)
target_link_libraries(okrobot_perception PUBLIC okrobot_core Eigen3::Eigen)
if(OKROBOT_WITH_TORCH)
  find_package(Torch REQUIRED)
  target_link_libraries(okrobot_perception PRIVATE ${TORCH_LIBRARIES})
  target_compile_definitions(okrobot_perception PRIVATE OKROBOT_WITH_TORCH=1)
endif()

# Mapping: floor + gravity, VoxelMap, ObstacleGrid, map files. PCL (RANSAC plane fit) is private
# and confined to one .cpp; link pcl_* targets, not ${PCL_LIBRARIES} (keeps VTK out).
find_package(PCL 1.13 REQUIRED COMPONENTS common sample_consensus features search kdtree)
okrobot_stage(mapping)
target_link_libraries(okrobot_mapping PUBLIC okrobot_core okrobot_scan okrobot_perception Eigen3::Eigen
  PRIVATE okrobot_store pcl_common pcl_sample_consensus)

# Query: text -> ranked candidates over a VoxelMap (similarity, colour, relations).
okrobot_stage(query)
target_link_libraries(okrobot_query PUBLIC okrobot_core okrobot_mapping okrobot_perception)

# Manipulation: grasp proposals from one RGB-D frame (antipodal + top-down, S - theta^4/10
# rescoring, gripper-box collision) and the drop point. PCL (normals, kd-tree) is private.
okrobot_stage(manipulation)
target_link_libraries(okrobot_manipulation PUBLIC okrobot_core Eigen3::Eigen
  PRIVATE pcl_common pcl_features pcl_search pcl_kdtree)

# The Stretch model (kinematics, limits, collision shapes): what planners see instead of a link.
okrobot_stage(model)
target_link_libraries(okrobot_model PUBLIC okrobot_core Eigen3::Eigen PRIVATE urdfdom::urdfdom_model)

# Motion planning and control (base controller, A*, placement, path follower, OMPL arm plans).
# Pure algorithms over the grid and the model. OMPL (no imported target in Debian's 1.5) is
# private and its headers stay inside engine/planning/arm_planner.cpp.
find_package(ompl REQUIRED)
okrobot_stage(planning)
target_link_libraries(okrobot_planning PUBLIC okrobot_core okrobot_mapping okrobot_model PRIVATE ${OMPL_LIBRARIES})
target_include_directories(okrobot_planning SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})

include(api/dds/dds.cmake)
okrobot_stage(robot)
target_compile_definitions(okrobot_robot PRIVATE OKROBOT_DDSC_SONAME="$<TARGET_SONAME_FILE_NAME:CycloneDDS::ddsc>")
target_link_libraries(okrobot_robot PUBLIC okrobot_core Eigen3::Eigen okrobot_dds_types okrobot_ddsc_headers
  PRIVATE okrobot_model okrobot_planning)

# The simulated Stretch (`okrobot sim`): the robot side of stretch_driver's DDS interface over
# the synthetic world. Cyclone is reached through the robot stage's lazy loader, like the link.
okrobot_stage(sim_robot)
target_link_libraries(okrobot_sim_robot PUBLIC okrobot_sim okrobot_robot okrobot_dds_types okrobot_ddsc_headers
  PRIVATE okrobot_model)

# The pick-and-drop state machine: the only stage that drives a RobotLink. PCL (ICP of head-camera
# depth against the map) is private and confined to engine/task/localizer.cpp.
find_package(PCL 1.13 REQUIRED COMPONENTS registration)
okrobot_stage(task)
target_link_libraries(okrobot_task PUBLIC okrobot_core okrobot_mapping okrobot_perception okrobot_query
  okrobot_model okrobot_planning okrobot_manipulation okrobot_robot
  PRIVATE pcl_common pcl_registration pcl_kdtree pcl_search)

# server/ : HTTP/WebSocket front end and the CLI. No engine header includes Beast or JSON types.
file(GLOB server_srcs CONFIGURE_DEPENDS server/*.cpp server/http/*.cpp server/cli/*.cpp)
list(FILTER server_srcs EXCLUDE REGEX ".*/main\\.cpp$")
add_library(okrobot_server STATIC ${server_srcs})
target_include_directories(okrobot_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(okrobot_server PUBLIC BOOST_BEAST_USE_STD_STRING_VIEW
  OKROBOT_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(okrobot_server PUBLIC okrobot_core okrobot_store okrobot_scan okrobot_sim okrobot_sim_robot
  okrobot_robot okrobot_perception okrobot_mapping okrobot_query okrobot_model okrobot_planning okrobot_manipulation
  okrobot_task Boost::system Boost::program_options
  PRIVATE libjpeg-turbo::turbojpeg)

add_executable(okrobot server/main.cpp)
target_link_libraries(okrobot PRIVATE okrobot_server)

if(OKROBOT_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
