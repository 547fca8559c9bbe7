# Build the example with CMake: integrate a generated scenario with the vscmg C API, no Python.
#
#   vscmg codegen examples/scenarios/balanced_wheels.toml -o out
#   cmake -S codegen/c/example -B out/build -DGEN=$PWD/out && cmake --build out/build
#   out/build/example
#
# GEN is the folder written by `vscmg codegen`; the model's name is read from its NAME_manifest.json
# (one per folder) and the precision from the generated header. The model and the API form the static
# library <name>_model, which a flight-software build can link on its own:
#   add_subdirectory(path/to/codegen/c/example) or copy the two add_library lines.
cmake_minimum_required(VERSION 3.13)
project(vscmg_example C)

set(GEN "" CACHE PATH "folder written by vscmg codegen")
if(NOT GEN)
  message(FATAL_ERROR "give -DGEN=<folder written by vscmg codegen>")
endif()
file(GLOB manifests "${GEN}/*_manifest.json")
list(LENGTH manifests n_manifests)
if(NOT n_manifests EQUAL 1)
  message(FATAL_ERROR "${GEN} must hold exactly one vscmg codegen output (a NAME_manifest.json), found ${n_manifests}")
endif()
get_filename_component(manifest "${manifests}" NAME)
string(REGEX REPLACE "_manifest\\.json$" "" NAME "${manifest}")
string(TOUPPER "${NAME}" NAME_UC)
file(STRINGS "${GEN}/${NAME}.h" float_line REGEX "^#define casadi_real float")
if(float_line)
  set(REAL float)
else()
  set(REAL double)
endif()
message(STATUS "vscmg model ${NAME} (${REAL}) from ${GEN}")

# ISO C99 without GNU extensions: with it GCC does not fuse multiplies and adds, so the C performs
# the symbolic model's operations with the same rounding. Never -ffast-math (it deletes the API's
# compensated summation). Every warning is an error.
function(vscmg_strict_c99 target)
  set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
  endif()
endfunction()

add_library(${NAME}_model STATIC "${GEN}/${NAME}.c" "${GEN}/vscmg_api.c")
target_include_directories(${NAME}_model PUBLIC "${GEN}")
target_compile_definitions(${NAME}_model PUBLIC VSCMG_API_REAL=${REAL})
vscmg_strict_c99(${NAME}_model)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # CasADi's generated functions do not use all of their arguments (iw, w, mem): the only warning
  # turned off, and only for the generated file.
  set_source_files_properties("${GEN}/${NAME}.c" PROPERTIES COMPILE_OPTIONS -Wno-unused-parameter)
endif()
find_library(MATH_LIBRARY m)
if(MATH_LIBRARY)
  target_link_libraries(${NAME}_model PUBLIC ${MATH_LIBRARY})
endif()

# An example program: SOURCES with the model's name, linked with the model.
function(vscmg_example target)
  add_executable(${target} ${ARGN})
  target_compile_definitions(${target} PRIVATE MODEL=${NAME} MODEL_UC=${NAME_UC})
  vscmg_strict_c99(${target})
  target_link_libraries(${target} PRIVATE ${NAME}_model)
endfunction()

vscmg_example(example main.c)

# The closed loop (a scenario with a [control] table: vscmg codegen writes vscmg_api_control.[ch]).
if(EXISTS "${GEN}/vscmg_api_control.c")
  vscmg_example(control_example control_main.c "${GEN}/vscmg_api_control.c")
endif()

# The onboard MPC (a scenario with an [mpc] table: vscmg codegen writes NAME_mpc.[ch] and vscmg_api_mpc.[ch]).
if(EXISTS "${GEN}/vscmg_api_mpc.c")
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    set_source_files_properties("${GEN}/${NAME}_mpc.c" PROPERTIES COMPILE_OPTIONS -Wno-unused-parameter)
  endif()
  vscmg_example(mpc_example mpc_main.c "${GEN}/${NAME}_mpc.c" "${GEN}/vscmg_api_mpc.c")
endif()
