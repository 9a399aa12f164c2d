"""Fleet scale: the offline commands over partitioned fleet logs, mapped on Dask.

A fleet's tidy event logs arrive as many partitions (one Parquet or CSV file per scooter and
day, or one recorded bag per trip); :mod:`.partitions` finds and reads them one at a time.
The work per partition is the project's own serial code (the training-table counts, the
batched filter, a block of simulated trips, one cross-validation repeat); :mod:`.cluster`
maps it over a Dask cluster (or in this process, for the serial reference run) and the
client reduces the partition results in partition order, so a result never depends on the
number of workers.  Exactness: docs/fitting.md, "Fleet scale on Dask".

Dask, distributed and pyarrow are the ``fleet`` extra; they are imported only inside the
functions that need them.
"""
