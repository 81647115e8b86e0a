"""The PsychoPy session: trials, responses, data files."""
