import os
import sys

# make the test-only reference modules (naive.py, naive_mp.py) importable
sys.path.insert(0, os.path.dirname(__file__))
