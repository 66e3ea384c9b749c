"""Behaviour held: the README's pipelines write the stage files they wrote before issue 12."""

import numpy as np
import pytest
from reference_pipelines import differences, digest_folder, load_reference


@pytest.mark.xdist_group("reference_pipelines")  # shares the pipelines' run with test_api_pipeline
def test_every_stage_file_matches_the_reference_dataset_for_dataset(reference_folder):
    problems = differences(digest_folder(reference_folder), load_reference())
    assert not problems, "\n".join(problems[:40])


def test_the_comparison_sees_a_changed_value_a_missing_dataset_and_a_changed_text():
    reference = {
        "a.h5:x": np.array([1.0, 2.0]),
        "a.h5:y": np.array("text"),
        "a.h5:z@parameters": np.array('{"a": 1, "b": 2}'),
    }
    same = {**reference, "a.h5:z@parameters": np.array('{"b": 2, "a": 1}')}
    assert differences(same, reference) == []
    changed = {**reference, "a.h5:x": np.array([1.0, 2.0 + 1e-6]), "a.h5:y": np.array("texts")}
    assert len(differences(changed, reference)) == 2
    assert differences({"a.h5:x": reference["a.h5:x"]}, reference)[0].startswith("missing")
