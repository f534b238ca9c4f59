#!/usr/bin/env bash
# Prints the table of the finite element core's verification (docs/verification.md, "The
# finite element core"): runs the tests of axifem that print a markdown row (`| test |
# result |`) one at a time, in release, in the order below, and prints the header and their
# rows. A failing test fails the script. Cargo's messages go to standard error.
#
# Usage: scripts/verification_core.sh
set -euo pipefail
cd "$(dirname "$0")/.."

# binary test (in the table's order)
tests=(
    "verification patch_test::displacement_patch_is_exact"
    "verification patch_test::mixed_patch_is_exact"
    "verification patch_test::linear_order_patches_are_exact"
    "solver element_tangent::element_tangent_matches_finite_differences"
    "solver newton_convergence::newton_converges_quadratically_at_finite_strain"
    "verification lame_thick_sphere::lame_small_load_compressible_and_nearly_incompressible"
    "verification neo_hookean_sphere::incompressible_inflation_matches_closed_form"
    "verification neo_hookean_sphere::nearly_incompressible_mixed_inflation_close_to_incompressible"
    "verification incompressible_limit::displacement_elements_are_accurate_below_the_mixed_threshold"
    "verification incompressible_limit::mixed_elements_reach_the_incompressible_limit_and_displacement_elements_lock"
    "verification incompressible_limit::linear_order_mixed_elements_do_not_lock"
    "verification homogeneous_relaxation::homogeneous_relaxation_matches_the_material_point_driver"
    "verification sls_sphere_correspondence::sls_sphere_ramp_hold_matches_correspondence_solution"
    "verification mesh_convergence::reaction_force_converges_with_the_expected_order"
    "verification mesh_convergence::linear_order_converges_at_order_two"
    "solver scene_allocation::elastic_scene_allocates_nothing"
    "solver scene_allocation::inert_dynamic_network_changes_nothing"
    "solver rotated_constraint::normal_constraint_along_z_equals_prescribed_uz"
    "solver rotated_constraint::inclined_constraint_is_exact"
    "solver active_set_hook::active_set_hook_supports_exact_frictionless_contact"
    "contact hertz::hertz_flat_on_sphere_between_plates"
    "contact hertz::hertz_rigid_sphere_on_sphere"
    "contact hertz::hertz_with_linear_elements"
    "contact exactness::exact_flat_pipette"
    "contact exactness::exact_sharp_pipette"
    "contact exactness::exact_flat_symmetry"
    "contact exactness::exact_sharp_symmetry"
    "solver time_stepping::failed_steps_are_cut_back_and_samples_are_exact"
    "solver errors::error_messages"
)

cargo test --release --quiet -p axifem --test verification --test solver --test contact --no-run >&2
echo "| test | result |"
echo "|---|---|"
for entry in "${tests[@]}"; do
    read -r binary name <<<"$entry"
    out=$(cargo test --release --quiet -p axifem --test "$binary" -- --exact "$name" --nocapture --test-threads 1)
    rows=$(grep -oE '\| .* \|$' <<<"$out" || true)
    if [[ -z $rows ]]; then
        echo "verification_core.sh: $binary $name printed no row" >&2
        exit 1
    fi
    printf '%s\n' "$rows"
done
