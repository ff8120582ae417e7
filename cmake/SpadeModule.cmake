# spade_add_module(NAME <name> DEPS <targets...> [PRIVATE_DEPS <targets...>] [TEST_DEPS <targets...>]
#                  [EXCLUDE <files...>])
#   Builds spade_<name> from every .cc in the current folder except *_test.cc and *_bench.cc, and one CTest
#   test per *_test.cc (linked with the module, its private dependencies and the shared gtest main).
#   DEPS: what the module's public headers need (PUBLIC); PRIVATE_DEPS: what only its .cc files use, so that a
#   consumer gets neither their include paths nor their definitions (linking a static library still pulls
#   them in). TEST_DEPS: what only the tests include.
# Warnings for the project's own targets (dependencies' headers are SYSTEM includes and stay quiet).
function(spade_target_warnings target)
  target_compile_options(${target} PRIVATE ${SPADE_WARNING_FLAGS})
endfunction()

function(spade_add_module)
  cmake_parse_arguments(ARG "" "NAME" "DEPS;PRIVATE_DEPS;TEST_DEPS;EXCLUDE" ${ARGN})
  file(GLOB _all CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
  set(_srcs "")
  set(_tests "")
  set(_benches "")
  foreach(f ${_all})
    get_filename_component(_n "${f}" NAME)
    if(_n IN_LIST ARG_EXCLUDE)
      continue()
    endif()
    if(_n MATCHES "_test\\.cc$")
      list(APPEND _tests "${f}")
    elseif(_n MATCHES "_bench\\.cc$")
      list(APPEND _benches "${f}")
    else()
      list(APPEND _srcs "${f}")
    endif()
  endforeach()
  set(_target spade_${ARG_NAME})
  if(_srcs)
    add_library(${_target} ${_srcs})
    target_include_directories(${_target} PUBLIC
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
      $<INSTALL_INTERFACE:include>)
    target_link_libraries(${_target} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
    if(OpenMP_CXX_FOUND)  # the module's at::parallel_for loops run on LibTorch's threads (top-level CMakeLists)
      target_link_libraries(${_target} PRIVATE OpenMP::OpenMP_CXX)
    endif()
    spade_target_warnings(${_target})
  else()
    add_library(${_target} INTERFACE)
    target_include_directories(${_target} INTERFACE
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
      $<INSTALL_INTERFACE:include>)
    target_link_libraries(${_target} INTERFACE ${ARG_DEPS} ${ARG_PRIVATE_DEPS})
  endif()
  set_property(GLOBAL APPEND PROPERTY SPADE_MODULES ${_target})
  if(SPADE_BUILD_TESTS)
    foreach(t ${_tests})
      get_filename_component(_tn "${t}" NAME_WE)
      set(_tt ${ARG_NAME}_${_tn})
      add_executable(${_tt} ${t})
      target_link_libraries(${_tt} PRIVATE ${_target} ${ARG_PRIVATE_DEPS} ${ARG_TEST_DEPS} spade_testing)
      spade_target_warnings(${_tt})
      add_test(NAME ${_tt} COMMAND ${_tt})
      # SKIP_RETURN_CODE: the gtest main exits 77 when tests skipped for a missing ../shared (CTest: Skipped).
      set_tests_properties(${_tt} PROPERTIES ENVIRONMENT "SPADE_SHARED_DIR=${SPADE_SHARED_DIR}" TIMEOUT 900
                                             SKIP_RETURN_CODE 77)
    endforeach()
  endif()
  if(SPADE_BUILD_BENCHMARKS)
    foreach(b ${_benches})
      get_filename_component(_bn "${b}" NAME_WE)
      add_executable(${ARG_NAME}_${_bn} ${b})
      target_link_libraries(${ARG_NAME}_${_bn} PRIVATE ${_target} ${ARG_PRIVATE_DEPS} benchmark::benchmark)
      spade_target_warnings(${ARG_NAME}_${_bn})
    endforeach()
  endif()
endfunction()
