# One GoogleTest executable per test file; ctest names are "<module>.<file>", labels say what
# kind of test it is (unit, integration, accuracy, slow).
include(GoogleTest)

add_library(tracemet_test_main STATIC test_main.cpp)
target_link_libraries(tracemet_test_main PUBLIC GTest::gtest GTest::gmock tracemet_core)
target_include_directories(tracemet_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# Tests find ../shared/data relative to the source tree.
target_compile_definitions(tracemet_test_main PUBLIC
  TRACEMET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# tracemet_add_test(<module> <name> LABELS <labels...> LIBS <targets...>)
# builds tests/<module>/<name>.cpp into test_<module>_<name>, registered as one ctest entry
# "<module>.<name>" (gtest runs all its cases), so ctest output stays readable.
function(tracemet_add_test module name)
  cmake_parse_arguments(T "" "TIMEOUT" "LABELS;LIBS" ${ARGN})
  set(target test_${module}_${name})
  add_executable(${target} ${name}.cpp)
  target_link_libraries(${target} PRIVATE tracemet_test_main ${T_LIBS})
  add_test(NAME ${module}.${name} COMMAND ${target} --gtest_color=no)
  if(NOT T_LABELS)
    set(T_LABELS unit)
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  set_tests_properties(${module}.${name} PROPERTIES LABELS "${T_LABELS}" TIMEOUT ${T_TIMEOUT}
    ENVIRONMENT "TRACEMET_SOURCE_DIR=${PROJECT_SOURCE_DIR};TRACEMET_BINARY_DIR=${PROJECT_BINARY_DIR}")
endfunction()

foreach(module core uncertainty geometry camera io stripe triangulate calib sim evaluate reports tools)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
