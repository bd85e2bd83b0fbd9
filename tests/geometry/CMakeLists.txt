# lib/geometry: the least-squares plane fit (both overloads, residual extremes, orientation).
tracemet_add_test(geometry plane_test LABELS unit LIBS tracemet_geometry)
