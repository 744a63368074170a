import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from rigkit import ROOT  # noqa: E402  (the tests folder is on sys.path from here)


#: Tests that start clusters, browsers, killed processes or many renders (``pytest -m "not slow"``
#: leaves them out for a fast loop; ``make test`` runs everything): whole modules, then single
#: tests by name (every parametrisation of that name). Each took over 5 s on two cores.
SLOW_MODULES = {"test_farm.py", "test_review_page.py"}
SLOW_TESTS = {
    "test_worker_killed_mid_task_loses_nothing", "test_extreme_but_valid_strengths_and_lengths_warn_nothing",
    "test_render_and_review_commands_take_a_spine_skeleton", "test_killed_render_resumes_to_the_same_frames",
    "test_interrupt_stops_cleanly_and_resume_completes", "test_pan_render_is_chunk_invariant_and_jobs_identical",
    "test_levels_of_the_sample_import_as_its_render",
    "test_a_linked_frame_range_starting_inside_a_hold_writes_the_whole_renders_bytes",
    "test_frame_range_equals_full_render_and_is_deterministic", "test_the_built_package_carries_the_sample",
    "test_graphs_step_each_channel_on_its_layer", "test_live2d_motion_through_the_main_commands",
    "test_folder_with_another_shots_frames_is_refused_unless_forced",
    "test_resume_with_changed_settings_renders_again", "test_forked_and_spawned_workers_write_the_same_bytes",
    "test_graphs_are_deterministic", "test_graphs_accept_a_motion3_alone",
    "test_every_command_creates_its_output_folder", "test_held_frames_are_identical_and_smooth_frames_differ",
    "test_a_frame_range_rendered_alone_equals_the_full_render",
    "test_fuzzed_documents_raise_only_project_errors", "test_fuzzed_part_images_decode_exactly_or_are_refused",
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
