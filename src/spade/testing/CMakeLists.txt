add_library(spade_testing STATIC testing.cc gtest_main.cc)
target_include_directories(spade_testing PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(spade_testing PUBLIC GTest::gtest GTest::gmock spade_util)
target_compile_definitions(spade_testing PRIVATE SPADE_DEFAULT_SHARED_DIR="${SPADE_SHARED_DIR}")
