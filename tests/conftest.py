import os

# keep torch and BLAS from oversubscribing the two CI cores while tests run
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
