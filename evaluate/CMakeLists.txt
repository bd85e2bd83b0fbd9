add_library(tracemet_evaluate step_height.cpp artefact_certificate.cpp decision.cpp
  parallel_planes.cpp cloud_point_terms.cpp step_evaluation.cpp sphere_evaluation.cpp
  # Master-piece frame chain (seed 001 §4.2): 3-2-1 datum frames and eq 23, with covariances.
  uncertain_transform.cpp datum_frame.cpp frame_chain.cpp
  # CAD alignment and deviations (seed 004 §3.6.2); the AABB tree is in tracemet_evaluate_cgal.
  mesh_distance.cpp align.cpp deviation.cpp deviation_map.cpp
  # 3-2-1 alignment from named datum features (tracemet align --datums).
  datum_alignment.cpp)
target_include_directories(tracemet_evaluate PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tracemet_evaluate PUBLIC tracemet_triangulate tracemet_uncertainty
  tracemet_geometry tracemet_core)

# Flatness (issue 5). CGAL (hull vertices, exact coplanarity, CGAL::Width_3; ~1 min and 1.6 GB
# to compile) lives alone in flatness_cgal.cpp, in its own target, so that CGAL's flags stay
# out of every other translation unit.
add_library(tracemet_evaluate_cgal STATIC flatness_cgal.cpp)
target_include_directories(tracemet_evaluate_cgal PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tracemet_evaluate_cgal PUBLIC tracemet_geometry tracemet_core
  PRIVATE CGAL::CGAL)
# The flatness Monte Carlo runs its trials with tbb::parallel_for (as lib/triangulate does).
find_package(TBB REQUIRED CONFIG)
target_sources(tracemet_evaluate PRIVATE flatness.cpp
  # The VDI/VDE 2634-2 flatness measurement error F on a certified flat (tracemet verify).
  flatness_error.cpp
  # The VDI/VDE 2634-2 probing form error P_F on a certified sphere (its trials run likewise),
  # and what the two Monte Carlo evaluations of a range share.
  probing_form.cpp range_monte_carlo.cpp)
target_link_libraries(tracemet_evaluate PUBLIC tracemet_evaluate_cgal PRIVATE TBB::tbb)
# The mesh distance's AABB tree (CGAL) goes to the same CGAL-only target.
target_sources(tracemet_evaluate_cgal PRIVATE mesh_distance_cgal.cpp)
# The deviation colour map (deviation_map.cpp) draws and encodes with OpenCV.
target_link_libraries(tracemet_evaluate PRIVATE opencv_imgproc opencv_imgcodecs)
# Verification (issue 8): plan reader, control charts and the SQLite history. SQLite has no CMake
# config on Debian, hence pkg-config; it stays PRIVATE to this target.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET GLOBAL sqlite3)
add_library(tracemet_verification verification_history.cpp control_chart.cpp
  verification_plan.cpp verification_checks.cpp
  # Coverage statistics of `tracemet verify --validate-uncertainty`.
  uncertainty_validation.cpp)
target_link_libraries(tracemet_verification PUBLIC tracemet_evaluate PRIVATE PkgConfig::SQLITE3)
