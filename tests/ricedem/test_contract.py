"""The run-folder contract (ricedem/contract.py) is what the mill's writer writes."""
from ricedem import contract
from ricedem.mill import output


def test_writer_columns_hold_the_contracted_ones():
    written = {"regions.csv": output.REGIONS_COLUMNS, "regions_err.csv": output.REGIONS_ERR_COLUMNS,
               "wear_profile.csv": output.PROFILE_COLUMNS,
               "grain_wear_convergence.csv": output.CONVERGENCE_COLUMNS,
               "screen_pressure.csv": output.SCREEN_COLUMNS}
    for name, cols in written.items():
        want = {**contract.RUN_FILES, **contract.OPTIONAL_FILES}[name]
        assert set(want) <= set(cols), name


def test_summary_holds_the_constants_the_run_used():
    res = {"total_g_s": 0.1, "by_type_g_s": {"pp": 0.05, "pr": 0.02, "ps": 0.03},
           "total_g_s_err": 0.01, "by_type_g_s_err": {"pp": 0.005, "pr": 0.002, "ps": 0.003},
           "per_region_g_s": [0.1], "per_region_g_s_err": [0.01],
           "whole_mill_g_s": {"pp": 0.05}, "whole_mill_g_s_err": {"pp": 0.005},
           "t_first": 1.0, "t_last": 2.0, "n_samples": 10, "n_blocks": 5,
           "share_above_breakage": 0.0, "breakage_speed_m_s": 10.0, "vn_mode_m_s": 0.1,
           "vn_mean_m_s": 0.2, "n_contacts_sampled": 100,
           "archard_K": 0.03, "hardness_Pa": 4e7, "grain_density_kg_m3": 1500.0,
           "impact_share_above_breakage": 0.0, "n_impacts_sampled": 10, "impact_vn_mean_m_s": 0.3}
    s = output.mill_summary(res, {"steady_state_s": 1.0})
    assert s[contract.CONSTANTS] == {contract.ARCHARD_K: 0.03, contract.HARDNESS_PA: 4e7,
                                     contract.DENSITY_KG_M3: 1500.0, contract.BREAKAGE_SPEED_M_S: 10.0}
    assert s[contract.RATE]["total"] == 0.1 and s[contract.RATE_ERR]["total"] == 0.01
