import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from rigkit import ROOT  # noqa: E402  (the tests folder is on sys.path from here)


#: Tests that start clusters, browsers, killed processes, subprocesses or many renders
#: (``pytest -m "not slow"`` leaves them out for a fast loop; ``make test`` runs everything):
#: whole modules, then single tests by name (every parametrisation of that name): those that
#: took 0.3 s or more (``pytest --durations``), which were three quarters of the fast loop.
SLOW_MODULES = {"test_farm.py", "test_review_page.py"}
SLOW_TESTS = {
    "test_the_shake_is_the_same_for_any_jobs_and_frame_range", "test_the_look_shot_shouts_and_shakes",
    "test_a_shout_holds_the_open_mouth_and_shakes_the_whole_character",
    "test_the_look_shot_shake_moves_its_frames",
    "test_a_vowel_mouth_shows_each_vowels_own_drawing",
    "test_a_spine_mouth_slot_with_vowel_attachments_is_a_vowel_mouth",
    "test_the_plan_sheet_and_page_show_the_shake",
    "test_a_psd_or_ora_mouth_group_with_the_five_vowels_imports_as_a_vowel_mouth",
    "test_the_exr_writer_writes_the_same_bytes_in_every_process",
    "test_a_body_that_never_arrives_times_out", "test_a_camera_grows_no_face_region",
    "test_a_character_imports_to_a_talking_shot_that_moves_mouth_and_eyes",
    "test_a_damaged_byte_is_an_error_or_a_skeleton_never_a_crash",
    "test_a_dead_worker_is_one_line_and_keeps_complete_frames",
    "test_a_sample_motion_baked_on_3s_plans_the_keys_of_the_smooth_one",
    "test_a_frame_range_rendered_alone_equals_the_full_render",
    "test_a_line_without_a_vowel_is_one_line",
    "test_a_linked_frame_range_starting_inside_a_hold_writes_the_whole_renders_bytes",
    "test_a_long_pan_and_a_zoom_out_within_the_limits_render",
    "test_a_phrase_ends_within_one_frame_on_every_phase",
    "test_a_spine_clipping_polygon_of_fewer_than_three_vertices_clips_nothing",
    "test_a_word_the_dictionary_lacks_is_one_line",
    "test_any_burst_opens_within_a_frame_of_its_offset_time", "test_bad_flags",
    "test_bad_input_is_one_line_exit_2_nothing_written", "test_cli_bad_layer_exits_2_with_one_line",
    "test_cli_bad_skel_is_one_line_and_writes_nothing", "test_cli_plan_reports_the_audio",
    "test_cli_takes_a_skel_everywhere_and_export_writes_json", "test_commands_write_their_outputs",
    "test_documented_commands_run", "test_each_extra_serves_its_one_path_and_the_core_renders",
    "test_each_sample_composites_its_triangles_in_draw_order",
    "test_english_vowels_from_the_cmu_dictionary", "test_every_command_creates_its_output_folder",
    "test_every_declared_dependency_is_imported", "test_every_help_shows_one_example_that_parses",
    "test_every_option_the_docs_show_exists", "test_every_segment_at_once_is_each_segment_alone",
    "test_extreme_but_valid_strengths_and_lengths_warn_nothing",
    "test_find_keys_baked_noisy_curves_are_thinned",
    "test_folder_with_another_shots_frames_is_refused_unless_forced",
    "test_forked_and_spawned_workers_write_the_same_bytes",
    "test_frame_checks_find_every_kind_of_damage",
    "test_frame_range_equals_full_render_and_is_deterministic", "test_frames_are_synced_to_the_disk",
    "test_fuzzed_documents_raise_only_project_errors",
    "test_fuzzed_part_images_decode_exactly_or_are_refused",
    "test_fuzzed_requests_get_an_answer_and_no_traceback",
    "test_gif_has_one_frame_per_output_frame_at_24_fps", "test_graphs_accept_a_motion3_alone",
    "test_graphs_are_deterministic", "test_graphs_eye_rows_merge_only_when_in_sync_and_arc_plot",
    "test_graphs_one_png_per_group_of_the_expected_size", "test_graphs_step_each_channel_on_its_layer",
    "test_held_frames_are_identical_and_smooth_frames_differ", "test_help_for_every_command",
    "test_holds_and_no_repeat_hold_for_any_dialogue",
    "test_interrupt_stops_cleanly_and_resume_completes", "test_invariant_1_keys_show_themselves",
    "test_jobs_and_link_give_identical_frames", "test_killed_render_resumes_to_the_same_frames",
    "test_levels_of_the_sample_import_as_its_render",
    "test_live2d_model_flag_through_plan_and_refused_for_a_rig",
    "test_live2d_motion_through_the_main_commands", "test_motion_camera_target_names_its_properties",
    "test_mouth_invariants", "test_mp4_reads_back_with_the_right_frames_and_size",
    "test_no_audio_no_audio_stream_and_gif_says_it_has_no_sound", "test_no_import_cycle",
    "test_no_segment_is_shorter_than_its_koma_whatever_the_overrides",
    "test_our_frames_are_within_40_db_of_spine_canvaskit",
    "test_pan_render_is_chunk_invariant_and_jobs_identical", "test_plan_invariants_on_random_shots",
    "test_readme_api_example_runs", "test_real_files_rest_pose_is_the_stored_composite",
    "test_real_speech_the_mouth_says_the_vowels_of_its_line",
    "test_recognition_is_deterministic_and_hears_the_english_line",
    "test_render_and_review_commands_take_a_spine_skeleton",
    "test_render_resume_renders_spoiled_frames_again",
    "test_render_resume_with_a_manifest_claiming_impossible_frames",
    "test_render_writes_png_and_exr_sequences", "test_repeated_values_are_the_previous_pose",
    "test_rerun_replaces_its_own_levels_and_refuses_others",
    "test_resume_removes_a_killed_renders_manifest_temporary",
    "test_resume_skips_complete_frames_and_matches_a_full_render",
    "test_resume_with_changed_settings_renders_again",
    "test_review_steps_show_progress_on_a_terminal_only", "test_rig_and_motion_without_a_shot",
    "test_sample_is_a_self_contained_folder_that_renders_anywhere",
    "test_saving_to_the_shot_goes_through_the_same_checks",
    "test_served_page_writes_the_notes_file_and_reads_it_back",
    "test_spine_mesh_over_the_triangle_limit_is_refused",
    "test_spine_vertex_data_that_does_not_fit_is_refused",
    "test_static_page_notes_add_edit_remove_and_download",
    "test_the_blink_walk_follows_its_rule_in_both_directions",
    "test_the_blinks_overlapping_each_shared_window_are_the_pairs_that_overlap",
    "test_the_built_package_carries_the_sample", "test_the_edge_check_sees_lazy_imports_of_io",
    "test_the_face_data_flows_one_way", "test_the_japanese_sample_line_comes_out_near_its_vowels",
    "test_the_look_shot_looks_off_looks_back_with_a_blink_and_says_its_line",
    "test_the_mouth_graph_shows_the_audio_envelope", "test_the_mouth_says_the_vowels_it_hears",
    "test_the_preview_movie_carries_the_dialogue", "test_the_real_files_cover_the_modes_and_features",
    "test_the_spine_model_and_pose_math_do_no_io", "test_the_stages_do_not_import_the_edges",
    "test_timesheet_level_folder_that_is_a_symlink_out_is_refused", "test_timing_model_doc_exists",
    "test_truncated_anywhere_is_one_line", "test_unexpected_failure_is_one_line",
    "test_unitys_skel_bytes_name_is_a_binary_skeleton_too", "test_unwritable_output_folder",
    "test_version_and_python_dash_m", "test_vowel_mouths_stand_in_and_roles_json_maps_other_names",
    "test_whole_pixel_pan_moves_the_pixels_exactly", "test_worker_killed_mid_task_loses_nothing",
    "test_world_transforms_match_the_runtime",
}


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a test of several seconds (clusters, browsers, kills, "
                            "fuzz, whole renders); leave out with -m 'not slow'")


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = getattr(item, "originalname", None) or item.name
        if item.path.name in SLOW_MODULES or name in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)


def pytest_addoption(parser):
    parser.addoption("--golden-update", action="store_true",
                     help="rewrite the reference images in tests/golden/")


@pytest.fixture
def golden_update(request):
    return request.config.getoption("--golden-update")


@pytest.fixture
def repo_root():
    return ROOT


@pytest.fixture(scope="session")
def sample_shot():
    """The sample's shots (``wave``, ``talk``, ``pan``, ``look``) opened once a session, by name.

    An `api.OpenShot` (rig, settings, plan) that tests share: read it, never change it.
    """
    from sakuga_render import api

    opened: dict[str, api.OpenShot] = {}

    def get(name: str) -> api.OpenShot:
        if name not in opened:
            opened[name] = api.open_shot(ROOT / "rigs" / "hana" / f"{name}.shot.json")
        return opened[name]
    return get
