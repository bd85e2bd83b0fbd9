# lib/stripe: API, options and failure modes (unit) and estimator accuracy against synthetic
# stripes with known truth (accuracy: bias, Cramér-Rao efficiency, honesty of the reported σ).
tracemet_add_test(stripe stripe_test LABELS unit LIBS tracemet_stripe)
tracemet_add_test(stripe stripe_accuracy_test LABELS accuracy LIBS tracemet_stripe)
