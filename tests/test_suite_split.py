"""The split of the test files between xdist workers (tests/conftest.py)."""

from conftest import COLD_FILE_SECONDS, worker_of_file


def test_the_longest_file_goes_first_onto_the_least_loaded_worker():
    assignment = worker_of_file({"a.py": 5.0, "b.py": 4.0, "c.py": 3.0, "d.py": 3.0}, 2)
    assert assignment == {"a.py": 0, "b.py": 1, "c.py": 1, "d.py": 0}  # loads 8 and 7


def test_the_measured_files_split_within_the_longest_file_of_each_other():
    assignment = worker_of_file(COLD_FILE_SECONDS, 2)
    loads = [sum(s for name, s in COLD_FILE_SECONDS.items() if assignment[name] == w) for w in (0, 1)]
    assert abs(loads[0] - loads[1]) <= max(COLD_FILE_SECONDS.values())
    assert set(assignment.values()) == {0, 1}
