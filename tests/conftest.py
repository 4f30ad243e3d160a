import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
# The planners' NLPs run in CasADi's virtual machine here: compiling them (baselines.nlp_compile) gives the same
# iterates to the last bit but takes the C compiler 10-100 s per problem; tests/test_nlp_compile.py covers it.
os.environ.setdefault("CABLETOW_NLP_JIT", "0")
