# fulcrum::core identify; see README.md. Ceres Solver (Debian libceres-dev) does the bounded
# least squares and the covariance; the model and its derivatives are ours (plants' sensitivities).
find_package(Ceres 2.1 REQUIRED)
file(GLOB FULCRUM_IDENTIFY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fulcrum_identify ${FULCRUM_IDENTIFY_SOURCES})
target_link_libraries(fulcrum_identify PUBLIC fulcrum_metrics PRIVATE Ceres::ceres)
