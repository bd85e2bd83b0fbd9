# lib/uncertainty: inputs and their validation, the GUM framework (JCGM 100 H.1), the Monte
# Carlo method (JCGM 101 §9.2, singular joint inputs), the JSON of the results, the expression
# language and the budget model files.
tracemet_add_test(uncertainty input_test LABELS unit LIBS tracemet_uncertainty)
tracemet_add_test(uncertainty gum_test LABELS unit LIBS tracemet_uncertainty)
tracemet_add_test(uncertainty monte_carlo_test LABELS unit LIBS tracemet_uncertainty)
tracemet_add_test(uncertainty expression_test LABELS unit LIBS tracemet_uncertainty)
tracemet_add_test(uncertainty model_file_test LABELS unit LIBS tracemet_uncertainty)
