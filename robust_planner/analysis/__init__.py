"""What a plan does on a plant: the plant simulator and its sensor, the measured start, identification from
recordings, the offline report, plots and the comparison with other planners (compare)."""
