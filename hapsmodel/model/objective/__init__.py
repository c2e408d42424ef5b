"""The objective of a population: the fused HAPS + satellite FIM kernel over receivers and
snapshots, the robust objectives composed over it, the per-snapshot kernel, Greedy-Add's rank-one
candidate values, the receiver-sharded average PEB and the day statistics of a configuration.
"""
