"""Ask/tell learners."""
