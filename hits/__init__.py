"""HITs: campaigns, HITs, assignments, qualifications and gold (Mechanical Turk concepts)."""
