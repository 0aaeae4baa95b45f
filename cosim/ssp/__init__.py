"""The system as an SSP 1.0 archive (System Structure and Parameterization).

Usage::

    from cosim.cases import CASES
    from cosim.system import PLANAR
    write_ssp("quadpayload.ssp", fmu_paths, PLANAR.connections, CASES)                 # every case
    write_ssp("case2.ssp", fmu_paths, PLANAR.connections, CASES, case_names=["case2"])  # one case

The archive holds ``SystemStructure.ssd`` and the FMUs under ``resources/``.
The SSD has one System with one Component per instance, every parameter,
input and output of each FMU as a typed connector (units in ``ssd:Units``),
every connection, a DefaultExperiment, and each case as a *named* parameter
set.

How the parameter sets are written, and why (libcosim 0.11.2 through
libcosimpy 0.0.6, ecos 0.7.2 through ecospy 0.7.2; read from their SSP
parsers and checked by running both):

* Both engines read parameter sets only from a **Component's**
  ``ssd:ParameterBindings``; a binding on the System is ignored by both.
  Both accept the set inline (``ssd:ParameterValues/ssv:ParameterSet``) or
  as a separate ``.ssv`` file (``source=``).  We write them inline: one file,
  nothing to keep in step.
* ecos applies the set named in ``init(parameter_set=...)``: it collects the
  sets of all components by name.  libcosim cannot be told a name through
  libcosimc: it applies the **first** binding of each component.  So every
  component gets one binding per case, in the same order, even where the
  case sets nothing on it (an empty ``ssv:Parameters``): otherwise libcosim
  would combine the first set of one component with another case's set of
  the next.  With ``case_names=[name]`` the archive holds that case alone,
  which is how a libcosim run picks its case.
* Both parsers match element names *with their prefix* (boost ptree and
  pugixml, neither namespace-aware), so the prefixes ``ssd``, ``ssc`` and
  ``ssv`` are not a choice here: they must be exactly these.
* OMSimulator (3.0) imports a system only if the root ``ssd:System`` carries
  an ``org.openmodelica`` annotation that says what kind of system it is:
  ``oms:FixedStepMaster`` ("oms-ma", our step size), a fixed-step
  co-simulation.  libcosim and ecos ignore it, and the SSP schema admits any
  XML inside ``ssc:Annotation``.
* A case's set holds only the values ``Case.parameters`` gives.  That
  defines the case completely, because every other parameter keeps the
  start value of the FMU's modelDescription, which is what our master does
  too (the set is applied on a freshly instantiated FMU by both engines).
"""
from .common import NS, SSD_NAME, SSPError
from .read import fmu_model_descriptions, parameter_set_names, read_connections, stale
from .schema import validate_ssd
from .write import write_ssp

__all__ = ["NS", "SSD_NAME", "SSPError", "fmu_model_descriptions", "parameter_set_names", "read_connections", "stale",
           "validate_ssd", "write_ssp"]
