# lib/geometry: the least-squares plane fit (both overloads, residual extremes, orientation).
tracemet_add_test(geometry plane_test LABELS unit LIBS tracemet_geometry)
# lib/geometry/spatial_order.h: the Morton order of points.
tracemet_add_test(geometry spatial_order_test LABELS unit LIBS tracemet_geometry)
